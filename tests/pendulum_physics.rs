//! The pendulum episode through its public interface: seeded torque draws
//! (one episode, `run_many` on any number of threads), bad policies and
//! settings refused without a panic, and the landscape shape of the
//! paper's §IV.B. The model and episode against closed forms and an
//! independent RK4 integration are unit tests in `src/sim/pendulum/tests.rs`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vbo::sim::pendulum::{
    run_many, BangBang, Episode, MassModel, PendulumError, PendulumSettings, Swingup,
};

fn point_mass() -> PendulumSettings {
    PendulumSettings::default()
}

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

#[test]
fn torque_draws_are_reproducible_with_a_seed() {
    let s = point_mass();
    let policy = BangBang::new(0.63, 1.14).unwrap();
    let draw = |seed: u64| -> Vec<Episode> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut runner = Swingup::new(s.clone()).unwrap();
        (0..20)
            .map(|_| runner.run(&policy, &mut rng).unwrap())
            .collect()
    };
    assert_eq!(draw(7), draw(7));
    assert_ne!(draw(7), draw(8));

    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let taus: Vec<f64> = (0..4000)
        .map(|_| s.draw_torque_max(&mut rng).unwrap())
        .collect();
    let (mean, std) = mean_std(&taus);
    println!("4000 draws of τ_max: mean {mean:.4}, std {std:.4}");
    assert!((mean - 4.0).abs() < 4.0 * 0.3 / 4000f64.sqrt());
    assert!((std / 0.3 - 1.0).abs() < 0.05);

    // run_many: job order, the same on 1 or 2 threads, and equal to
    // sequential runs with the same per-job seeds.
    let jobs: Vec<(BangBang, u64)> = (0..16).map(|i| (policy, 100 + i)).collect();
    let on = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_many(&s, &jobs).unwrap())
    };
    let sequential: Vec<Episode> = jobs
        .iter()
        .map(|(p, seed)| {
            Swingup::new(s.clone())
                .unwrap()
                .run(p, &mut ChaCha8Rng::seed_from_u64(*seed))
                .unwrap()
        })
        .collect();
    assert_eq!(on(1), sequential);
    assert_eq!(on(2), sequential);
}

#[test]
fn bad_policies_and_settings_are_errors_not_panics() {
    for (t1, t2) in [
        (f64::NAN, 1.0),
        (1.0, f64::INFINITY),
        (-0.01, 1.0),
        (1.0, 1.5000001),
    ] {
        let err = BangBang::new(t1, t2).unwrap_err();
        assert!(matches!(
            err,
            PendulumError::PolicyNotFinite { .. } | PendulumError::PolicyOutOfBounds { .. }
        ));
        println!("{err}");
    }
    assert_eq!(
        BangBang::from_params(&[0.5]).unwrap_err(),
        PendulumError::PolicyLength(1)
    );
    assert!(BangBang::from_params(&[0.0, 1.5]).is_ok());

    let mut runner = Swingup::new(point_mass()).unwrap();
    let p = BangBang::new(0.5, 0.5).unwrap();
    assert!(matches!(
        runner.run_with_torque(&p, f64::NAN),
        Err(PendulumError::TorqueNotFinite(_))
    ));

    for (name, bad) in [
        (
            "dt",
            PendulumSettings {
                dt: 0.0,
                ..point_mass()
            },
        ),
        (
            "dt",
            PendulumSettings {
                dt: 5.0,
                ..point_mass()
            },
        ),
        (
            "torque_std",
            PendulumSettings {
                torque_std: -0.1,
                ..point_mass()
            },
        ),
        (
            "length",
            PendulumSettings {
                length: f64::NAN,
                ..point_mass()
            },
        ),
        (
            "termination_angle",
            PendulumSettings {
                termination_angle: 4.0,
                ..point_mass()
            },
        ),
        (
            "gravity",
            PendulumSettings {
                gravity: f64::INFINITY,
                ..point_mass()
            },
        ),
    ] {
        let err = Swingup::new(bad).unwrap_err();
        println!("{err}");
        assert!(matches!(err, PendulumError::Setting { name: n, .. } if n == name));
    }

    // The scenario section: defaults fill in, unknown keys are refused.
    let parsed: PendulumSettings =
        toml::from_str("torque_std = 0.0\nmass_model = \"uniform_rod\"").unwrap();
    assert_eq!(
        parsed,
        PendulumSettings {
            torque_std: 0.0,
            mass_model: MassModel::UniformRod,
            ..point_mass()
        }
    );
    let err = toml::from_str::<PendulumSettings>("torque_sd = 0.3").unwrap_err();
    assert!(err.to_string().contains("torque_sd"), "{err}");
    assert!(toml::from_str::<PendulumSettings>("mass_model = \"sphere\"").is_err());
}

/// Mean, std, reach rate and the swing counts of the reached episodes.
fn summary(episodes: &[Episode]) -> (f64, f64, f64, Vec<u32>) {
    let costs: Vec<f64> = episodes.iter().map(|e| e.cost).collect();
    let (mean, std) = mean_std(&costs);
    let reached: Vec<u32> = episodes
        .iter()
        .filter(|e| e.reached)
        .map(|e| e.swings)
        .collect();
    let rate = reached.len() as f64 / episodes.len() as f64;
    (mean, std, rate, reached)
}

#[test]
fn landscape_has_the_papers_shape() {
    let s = point_mass();
    let n = 1000;
    // The same τ_max draws for every policy (common random numbers).
    let sample = |t1, t2| {
        let jobs: Vec<(BangBang, u64)> = (0..n)
            .map(|i| (BangBang::new(t1, t2).unwrap(), i))
            .collect();
        run_many(&s, &jobs).unwrap()
    };
    let averse = summary(&sample(0.63, 1.14));
    let count = |swings: &[u32], k| swings.iter().filter(|&&w| w == k).count();
    println!(
        "[0.63, 1.14] over {n} draws: mean J {:.5} (x236 = {:.2}), std {:.5}, reach {:.1}%, reached in 3 swings {}/{}",
        averse.0,
        236.0 * averse.0,
        averse.1,
        100.0 * averse.2,
        count(&averse.3, 3),
        averse.3.len()
    );
    // The risk-averse policy: reliable, always three swings.
    assert!(averse.2 >= 0.98, "reach rate {}", averse.2);
    assert_eq!(count(&averse.3, 3), averse.3.len());

    for (t1, t2) in [(0.0, 1.0), (1.0, 1.5), (1.03, 1.5)] {
        let two = summary(&sample(t1, t2));
        println!(
            "[{t1}, {t2}] over {n} draws: mean J {:.5} (x236 = {:.2}, {:+.1}% vs [0.63, 1.14]), std {:.5} ({:.1}x), reach {:.1}%, reached in 2 / 3 swings {} / {}",
            two.0,
            236.0 * two.0,
            100.0 * (two.0 / averse.0 - 1.0),
            two.1,
            two.1 / averse.1,
            100.0 * two.2,
            count(&two.3, 2),
            count(&two.3, 3)
        );
        // Two-swing attempts are risky: at least 3x the cost spread, and
        // they reach upright less often.
        assert!(two.1 >= 3.0 * averse.1);
        assert!(two.2 < averse.2);
        // They do go up in two swings given a strong actuator.
        let strong = Swingup::new(s.clone())
            .unwrap()
            .run_with_torque(&BangBang::new(t1, t2).unwrap(), 4.6)
            .unwrap();
        assert!(strong.reached && strong.swings == 2, "{strong:?}");
        // Where eq. 20 as written departs from the paper's text (§IV.B says
        // the two-swing regions have low expected cost): their mean is
        // higher than the three-swing policy's, as an independent numpy
        // re-simulation found too (issue #6). Pinned so a change shows.
        assert!(two.0 > averse.0);
    }

    // Fig. 4's orderings at τ_max = 3.4, 4.0, 4.6: the risk-averse policy is
    // cheaper at the two weaker torques, the risk-seeking one at the
    // strongest.
    let mut runner = Swingup::new(s.clone()).unwrap();
    let mut cost = |t1, t2, tau| {
        runner
            .run_with_torque(&BangBang::new(t1, t2).unwrap(), tau)
            .unwrap()
            .cost
    };
    for (tau, averse_cheaper) in [(3.4, true), (4.0, true), (4.6, false)] {
        let (a, r) = (cost(0.63, 1.14, tau), cost(1.03, 1.5, tau));
        println!(
            "τ = {tau}: J(averse) = {a:.5} (x236 = {:.1}), J(seeking) = {r:.5} (x236 = {:.1})",
            236.0 * a,
            236.0 * r
        );
        assert_eq!(a < r, averse_cheaper);
    }
}
