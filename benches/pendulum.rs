//! One swing-up episode of the noisy pendulum (the unit of work of `vbo
//! grid` and of every pendulum trial) with both ODE solvers, and the bare
//! ODE step. At the default `dt` = 4 ms an episode that runs to the horizon
//! takes 875 steps; the risk-averse policy stops at about 2.94 s (735
//! steps). µs per step = episode time / steps.

use criterion::{criterion_group, criterion_main, Criterion};
use vbo::sim::pendulum::{BangBang, Pendulum, PendulumSettings, Stepper, Swingup};

fn benches(c: &mut Criterion) {
    // [1.5, 0.2] at τ = 4 never reaches upright: every step runs.
    let full = BangBang::new(1.5, 0.2).expect("valid policy");
    let averse = BangBang::new(0.63, 1.14).expect("valid policy");
    for stepper in [Stepper::Exact, Stepper::Quick] {
        let settings = PendulumSettings {
            stepper,
            ..PendulumSettings::default()
        };
        let steps = (settings.horizon / settings.dt).round();
        let mut runner = Swingup::new(settings.clone()).expect("valid settings");
        c.bench_function(&format!("episode_{steps}_steps_{stepper:?}"), |b| {
            b.iter(|| runner.run_with_torque(&full, 4.0).expect("runs"))
        });
        c.bench_function(&format!("episode_averse_0.63_1.14_{stepper:?}"), |b| {
            b.iter(|| runner.run_with_torque(&averse, 4.0).expect("runs"))
        });
        let mut model = Pendulum::new(&settings).expect("valid settings");
        c.bench_function(&format!("ode_step_{stepper:?}"), |b| {
            b.iter(|| model.step(1.0, settings.dt).expect("steps"))
        });
    }
}

criterion_group!(pendulum, benches);
criterion_main!(pendulum);
