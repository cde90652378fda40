//! A batch of suggestions (issue #19): `suggest_batch` of 4 against a single
//! suggestion on Fig. 1 at N = 30 trials. The batch fits once and believes
//! its earlier members for the later ones, so it costs one fit and four
//! acquisition maximizations (target: at most 4× a single suggestion).
//! The same on the failure mixture (`failures = "mixture"`, trials above
//! x = 0.8 falling at cost 3), whose later members search the mixture
//! built on the cost model's believer, and with a `cb` phase at κ = 1.5 in
//! place of the EI phase, whose later members maximize the softplus of CB
//! times the local penalties.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vbo::optimizer::Optimizer;
use vbo::scenario::Scenario;

/// Fig. 1's optimizer holding 30 random trials, with a seed whose next
/// suggestion is a model-based one (not the ε coin); with `falls`, the
/// trials above x = 0.8 fall and the failure mixture models them; with
/// `cb`, the EI phase is a CB phase at κ = 1.5.
fn fig1_with_30(falls: bool, cb: bool) -> Optimizer {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fig1-synthetic-vbo.toml");
    let mut text = std::fs::read_to_string(&path).expect("scenario reads");
    if cb {
        text = text.replace(
            "kind = \"ei\"\ncount = 10\nxi = 1.0\nepsilon = 0.25",
            "kind = \"cb\"\ncount = 10\nkappa = 1.5",
        );
    }
    if falls {
        text = text.replace(
            "priors = \"default\"\n",
            "priors = \"default\"\nfailures = \"mixture\"\n",
        ) + "\n[failures]\npolicy = \"penalty\"\npenalty = 3.0\n";
    }
    let scenario = Scenario::parse(&text, "fig1.toml").expect("scenario parses");
    let objective = scenario.objective();
    (1..)
        .map(|seed| {
            let mut optimizer = Optimizer::new(scenario.settings().clone(), seed);
            let mut rng = ChaCha8Rng::seed_from_u64(99);
            for _ in 0..30 {
                let theta = vec![rng.gen::<f64>()];
                let cost = objective.evaluate(&theta, &mut rng).expect("trial").cost;
                if falls && theta[0] > 0.8 {
                    optimizer.fail(&theta).expect("valid trial");
                } else {
                    optimizer.observe(&theta, cost).expect("valid trial");
                }
            }
            optimizer
        })
        .find(|o| o.suggest().is_ok_and(|s| !s.random))
        .expect("some seed suggests by the model")
}

fn benches(c: &mut Criterion) {
    let mut group = c.benchmark_group("suggest_batch");
    group.sample_size(10);
    for (falls, cb, name) in [
        (false, false, "fig1_n30"),
        (true, false, "fig1_mixture_n30"),
        (false, true, "fig1_cb_n30"),
    ] {
        let optimizer = fig1_with_30(falls, cb);
        assert_eq!(optimizer.suggest().expect("suggests").phase == "cb", cb);
        let fitted = optimizer.fit().expect("fits");
        assert_eq!(fitted.failures().is_some(), falls);
        for count in [1, 4] {
            group.bench_function(format!("{name}_count{count}"), |b| {
                b.iter(|| optimizer.suggest_batch(&[], count).expect("suggests"))
            });
        }
    }
    group.finish();
}

criterion_group!(batch, benches);
criterion_main!(batch);
