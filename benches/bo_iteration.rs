//! One full VBO iteration (refit the VHGP with its restarts, then maximize
//! EI with 25 restarts) on Hartmann-3 with input-dependent noise, at N = 20
//! and N = 45 trials; and at N = 45 a `vbo-plus` iteration (the flat-fit
//! guard and the risk EI), which issue #17 wants within 2× of VBO's. With
//! falls (trials with θ₁ + θ₂ > 1.2 fall and cost 3 + θ₁), the same two
//! iterations on the failure mixture (`failures = "mixture"`: the GP
//! classifier's fit and the mixture's EI or risk EI on top).

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vbo::optimizer::{FailureModel, Optimizer, Preset};
use vbo::scenario::Scenario;

/// An optimizer holding `n` random trials, with a seed whose next
/// suggestion is a model-based one (not the ε-random coin).
fn optimizer_with(n: usize, preset: Preset, falls: FailureModel) -> Optimizer {
    (1..)
        .map(|seed| trials(n, seed, preset, falls))
        .find(|o| o.suggest().is_ok_and(|s| !s.random))
        .expect("some seed suggests by EI")
}

/// `n` random trials; with the mixture, those with θ₁ + θ₂ > 1.2 fall.
fn trials(n: usize, seed: u64, preset: Preset, falls: FailureModel) -> Optimizer {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/hartmann3-vbo.toml");
    let scenario = Scenario::load(&path).expect("scenario loads");
    let objective = scenario.objective();
    let settings = scenario.settings().with_preset(preset).with_failures(falls);
    let mut optimizer = Optimizer::new(settings, seed);
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for _ in 0..n {
        let theta: Vec<f64> = (0..3).map(|_| rng.gen::<f64>()).collect();
        let cost = objective.evaluate(&theta, &mut rng).expect("trial").cost;
        if falls == FailureModel::Mixture && theta[0] + theta[1] > 1.2 {
            optimizer
                .observe_fall(&theta, 3.0 + theta[0])
                .expect("valid trial");
        } else {
            optimizer.observe(&theta, cost).expect("valid trial");
        }
    }
    optimizer
}

fn benches(c: &mut Criterion) {
    let mut group = c.benchmark_group("vbo_iteration");
    group.sample_size(10);
    let noise = FailureModel::Noise;
    let mixture = FailureModel::Mixture;
    for (n, preset, falls, name) in [
        (20, Preset::None, noise, "hartmann3_n20"),
        (45, Preset::None, noise, "hartmann3_n45"),
        (45, Preset::VboPlus, noise, "hartmann3_n45_vbo_plus"),
        (45, Preset::None, mixture, "hartmann3_n45_mixture"),
        (
            45,
            Preset::VboPlus,
            mixture,
            "hartmann3_n45_vbo_plus_mixture",
        ),
    ] {
        let optimizer = optimizer_with(n, preset, falls);
        group.bench_function(name, |b| b.iter(|| optimizer.suggest().expect("suggests")));
    }
    group.finish();
}

criterion_group!(bo_iteration, benches);
criterion_main!(bo_iteration);
