//! One full VBO iteration (refit the VHGP with its restarts, then maximize
//! EI with 25 restarts) on Hartmann-3 with input-dependent noise, at N = 20
//! and N = 45 trials; and at N = 45 a `vbo-plus` iteration (the flat-fit
//! guard and the risk EI), which issue #17 wants within 2× of VBO's.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vbo::optimizer::{Optimizer, Preset};
use vbo::scenario::Scenario;

/// An optimizer holding `n` random trials, with a seed whose next
/// suggestion is a model-based one (not the ε-random coin).
fn optimizer_with(n: usize, preset: Preset) -> Optimizer {
    (1..)
        .map(|seed| trials(n, seed, preset))
        .find(|o| o.suggest().is_ok_and(|s| !s.random))
        .expect("some seed suggests by EI")
}

fn trials(n: usize, seed: u64, preset: Preset) -> Optimizer {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/hartmann3-vbo.toml");
    let scenario = Scenario::load(&path).expect("scenario loads");
    let objective = scenario.objective();
    let mut optimizer = Optimizer::new(scenario.settings().with_preset(preset), seed);
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for _ in 0..n {
        let theta: Vec<f64> = (0..3).map(|_| rng.gen::<f64>()).collect();
        let cost = objective.evaluate(&theta, &mut rng).expect("trial").cost;
        optimizer.observe(&theta, cost).expect("valid trial");
    }
    optimizer
}

fn benches(c: &mut Criterion) {
    let mut group = c.benchmark_group("vbo_iteration");
    group.sample_size(10);
    for (n, preset, name) in [
        (20, Preset::None, "hartmann3_n20"),
        (45, Preset::None, "hartmann3_n45"),
        (45, Preset::VboPlus, "hartmann3_n45_vbo_plus"),
    ] {
        let optimizer = optimizer_with(n, preset);
        group.bench_function(name, |b| b.iter(|| optimizer.suggest().expect("suggests")));
    }
    group.finish();
}

criterion_group!(bo_iteration, benches);
criterion_main!(bo_iteration);
