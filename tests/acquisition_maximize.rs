//! Maximizing criteria: CB picks the basin its κ asks for, constraints hold,
//! random starts move where EI underflows, bad input is an error.

#[allow(dead_code)]
mod support;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use support::{bumps, constant, two_basins, FieldSurrogate, KernelSurrogate};
use vbo::acquisition::{maximize, select_cb, Acquisition, AcquisitionError, Criterion};
use vbo::optim::Slsqp;
use vbo::surrogate::Surrogate;

fn unit_box(dim: usize) -> Slsqp {
    Slsqp::new(vec![0.0; dim], vec![1.0; dim]).expect("valid box")
}

#[test]
fn cb_picks_the_low_noise_basin_when_averse_and_the_noisy_one_when_seeking() {
    let surrogate = two_basins();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let picks = select_cb(&surrogate, &unit_box(1), &[1.5, -1.5, 0.0], 25, &mut rng)
        .expect("selection succeeds");
    for s in &picks {
        println!(
            "kappa {:+.1}: z = {:.4}, mean {:.4}, std {:.4}, CB {:.4}, failed {}",
            s.kappa, s.z[0], s.mean, s.std, s.score, s.failed
        );
    }
    let (averse, seeking) = (&picks[0], &picks[1]);
    assert!(
        (averse.z[0] - 0.25).abs() < 0.05,
        "κ = 1.5 chose {:?}",
        averse.z
    );
    assert!(
        (seeking.z[0] - 0.75).abs() < 0.05,
        "κ = −1.5 chose {:?}",
        seeking.z
    );
    assert!(averse.std < seeking.std);
    // The reported statistics are the surrogate's at the chosen point.
    for s in &picks {
        let p = surrogate.predict(&s.z);
        assert_eq!(s.mean, p.mean());
        assert_eq!(s.std, p.variance().sqrt());
        assert!((s.score - (-s.mean - s.kappa * s.std)).abs() <= 1e-12);
    }
}

#[test]
fn cb_selection_beats_a_dense_scan() {
    let surrogate = two_basins();
    for kappa in [1.5, -1.5, 0.3] {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let pick =
            &select_cb(&surrogate, &unit_box(1), &[kappa], 25, &mut rng).expect("selects")[0];
        let acquisition = Acquisition::new(&surrogate, &Criterion::Cb { kappa }).expect("valid");
        let scan = (0..=10_000)
            .map(|i| acquisition.score(&[i as f64 / 10_000.0]).expect("scores"))
            .fold(f64::NEG_INFINITY, f64::max);
        println!(
            "kappa {kappa}: maximizer {:.10}, scan {scan:.10}",
            pick.score
        );
        assert!(pick.score >= scan - 1e-9);
    }
}

/// A 2-D surrogate whose mean is lowest at (0.8, 0.2), outside θ₁ ≤ θ₂.
fn tilted() -> FieldSurrogate {
    FieldSurrogate {
        dim: 2,
        latent_mean: bumps(0.0, -1.0, 0.25, vec![vec![0.8, 0.2]]),
        latent_var: constant(0.05),
        noise_log_mean: constant(-3.0),
        noise_log_var: constant(0.2),
        sigma_f: 1.0,
        training: vec![vec![0.2, 0.3], vec![0.4, 0.9], vec![0.7, 0.1]],
    }
}

/// The unit square with z₁ ≤ z₂ (model space).
fn above_the_diagonal() -> Slsqp {
    unit_box(2)
        .with_linear(vec![1.0, -1.0], 0.0)
        .expect("valid")
}

#[test]
fn every_criterion_respects_the_linear_constraint() {
    let surrogate = tilted();
    let problem = above_the_diagonal();
    let criteria = [
        Criterion::GpEi { xi: 0.0 },
        Criterion::vhgp_ei(0.0),
        Criterion::eri(1.0, 0.0),
        Criterion::Cb { kappa: 0.5 },
    ];
    for criterion in &criteria {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let choice = maximize(&surrogate, criterion, &problem, 25, &mut rng).expect("maximizes");
        let violation = choice.z[0] - choice.z[1];
        println!(
            "{}: z = {:?}, violation {violation:e}, failed {}",
            criterion.name(),
            choice.z,
            choice.failed
        );
        assert!(
            violation <= 1e-9,
            "{} violates z₁ ≤ z₂ by {violation}",
            criterion.name()
        );
        // The constraint binds: the unconstrained optimum is infeasible.
        assert!(
            violation > -1e-4,
            "{} did not reach the constraint",
            criterion.name()
        );
    }
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for s in
        select_cb(&surrogate, &problem, &[2.0, 0.0, -1.5, -2.0], 25, &mut rng).expect("selects")
    {
        assert!(
            s.z[0] - s.z[1] <= 1e-9,
            "κ = {} violates the constraint: {:?}",
            s.kappa,
            s.z
        );
    }
}

/// A steep bowl: far from its centre EI underflows to exactly 0.
fn steep_bowl() -> FieldSurrogate {
    FieldSurrogate {
        dim: 2,
        latent_mean: Box::new(|z: &[f64]| {
            let d: Vec<f64> = z.iter().map(|z| z - 0.2).collect();
            (
                40.0 * d.iter().map(|d| d * d).sum::<f64>(),
                d.iter().map(|d| 80.0 * d).collect(),
            )
        }),
        latent_var: constant(1e-3),
        noise_log_mean: constant(1e-3_f64.ln()),
        noise_log_var: constant(0.01),
        sigma_f: 1.0,
        training: vec![vec![0.25, 0.25]],
    }
}

#[test]
fn a_start_where_ei_underflows_still_climbs_to_the_maximum() {
    let surrogate = steep_bowl();
    let criterion = Criterion::vhgp_ei(0.01);
    let acquisition = Acquisition::new(&surrogate, &criterion).expect("valid");
    let far = [0.95, 0.9];
    let mut gradient = [0.0; 2];
    let ln_ei = acquisition.objective(&far, &mut gradient).expect("scores");
    let ei = acquisition.score(&far).expect("scores");
    println!("at {far:?}: EI = {ei:e}, ln EI = {ln_ei:e}, gradient {gradient:?}");
    assert_eq!(ei, 0.0, "the test needs a start where EI underflows");
    assert!(ln_ei.is_finite() && gradient.iter().all(|g| g.is_finite() && *g < 0.0));

    // SLSQP on ln EI from there alone, versus the maximum found from a start
    // next to the bowl's centre.
    let problem = unit_box(2);
    let climb = |start: &[f64]| {
        problem
            .minimize(
                |z, g| {
                    let v = acquisition.objective(z, g).unwrap_or(f64::NAN);
                    g.iter_mut().for_each(|g| *g = -*g);
                    -v
                },
                start,
            )
            .expect("converges")
    };
    let from_far = climb(&far);
    let from_near = climb(&[0.21, 0.22]);
    println!(
        "from far: {:?} ({} evals); from near: {:?}",
        from_far.x, from_far.evaluations, from_near.x
    );
    assert!((from_far.value - from_near.value).abs() <= 1e-6 * from_near.value.abs());
    assert!(from_far
        .x
        .iter()
        .zip(&from_near.x)
        .all(|(a, b)| (a - b).abs() < 1e-4));
    assert!(acquisition.score(&from_far.x).expect("scores") > 0.0);
}

#[test]
fn maximization_in_3d_beats_random_search_and_is_reproducible() {
    let surrogate = KernelSurrogate::new(45, 3, 1);
    let problem = unit_box(3);
    for criterion in [
        Criterion::vhgp_ei(1.0),
        Criterion::eri(1.0, 0.1),
        Criterion::Cb { kappa: 1.0 },
    ] {
        let run = || {
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            maximize(&surrogate, &criterion, &problem, 25, &mut rng).expect("maximizes")
        };
        let choice = run();
        assert_eq!(choice, run(), "same seed, same choice");
        let acquisition = Acquisition::new(&surrogate, &criterion).expect("valid");
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        let random_best = (0..5000)
            .map(|_| {
                let z = vbo::optim::uniform_start(&problem, &mut rng);
                acquisition.score(&z).expect("scores")
            })
            .fold(f64::NEG_INFINITY, f64::max);
        println!(
            "{}: score {:.6e} at {:?} ({} starts, {} failed); best of 5000 random {:.6e}",
            criterion.name(),
            choice.score,
            choice.z,
            choice.starts,
            choice.failed,
            random_best
        );
        assert!(choice.score >= random_best);
        assert_eq!(choice.starts, 25 + vbo::acquisition::BEST_STARTS);
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let surrogate = tilted();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let problem = unit_box(2);
    let err = |c: Criterion| Acquisition::new(&surrogate, &c).err();
    assert!(matches!(
        err(Criterion::GpEi { xi: f64::NAN }),
        Some(AcquisitionError::InvalidSetting { setting: "xi", .. })
    ));
    assert!(matches!(
        err(Criterion::Cb {
            kappa: f64::INFINITY
        }),
        Some(AcquisitionError::InvalidSetting {
            setting: "kappa",
            ..
        })
    ));
    assert!(matches!(
        err(Criterion::VhgpEi { xi: 0.0, nodes: 1 }),
        Some(AcquisitionError::NodeCount { nodes: 1, .. })
    ));
    assert!(matches!(
        err(Criterion::Eri {
            kappa: 0.0,
            xi0: 0.0,
            nodes: 100_000
        }),
        Some(AcquisitionError::NodeCount { .. })
    ));

    let empty = FieldSurrogate {
        training: vec![],
        ..tilted()
    };
    assert!(matches!(
        Acquisition::new(&empty, &Criterion::vhgp_ei(0.0)).err(),
        Some(AcquisitionError::NoEvaluations { .. })
    ));
    // CB needs no incumbent.
    assert!(maximize(&empty, &Criterion::Cb { kappa: 1.0 }, &problem, 5, &mut rng).is_ok());

    let bad_sigma = FieldSurrogate {
        sigma_f: 0.0,
        ..tilted()
    };
    assert!(matches!(
        Acquisition::new(&bad_sigma, &Criterion::vhgp_ei(1.0)).err(),
        Some(AcquisitionError::SignalStd(_))
    ));

    let acquisition = Acquisition::new(&surrogate, &Criterion::vhgp_ei(0.0)).expect("valid");
    assert!(matches!(
        acquisition.score(&[0.5]),
        Err(AcquisitionError::Dimension { got: 1, .. })
    ));
    assert!(matches!(
        maximize(
            &surrogate,
            &Criterion::vhgp_ei(0.0),
            &unit_box(3),
            5,
            &mut rng
        ),
        Err(AcquisitionError::Dimension { got: 3, .. })
    ));

    let nan = FieldSurrogate {
        latent_var: constant(f64::NAN),
        ..tilted()
    };
    assert!(matches!(
        Acquisition::new(&nan, &Criterion::vhgp_ei(0.0)).err(),
        Some(AcquisitionError::NonFinitePrediction { .. })
    ));
    // A surrogate that is NaN everywhere makes every start fail: an error.
    assert!(matches!(
        maximize(&nan, &Criterion::Cb { kappa: 0.0 }, &problem, 5, &mut rng),
        Err(AcquisitionError::Optim(_))
    ));
}

/// Random starts are drawn from the box, so they need a finite one; from the
/// evaluated policies alone (no restarts) an unbounded box is fine.
#[test]
fn random_starts_need_a_finite_box_and_zero_restarts_do_not() {
    let surrogate = tilted();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let open = Slsqp::new(vec![0.0, 0.0], vec![1.0, f64::INFINITY]).expect("valid box");
    let cb = Criterion::Cb { kappa: 0.0 };
    assert!(matches!(
        maximize(&surrogate, &cb, &open, 5, &mut rng),
        Err(AcquisitionError::Optim(
            vbo::optim::OptimError::InvalidProblem(_)
        ))
    ));
    let below = Slsqp::new(vec![f64::NEG_INFINITY, 0.0], vec![1.0, 1.0]).expect("valid box");
    assert!(matches!(
        maximize(&surrogate, &cb, &below, 5, &mut rng),
        Err(AcquisitionError::Optim(
            vbo::optim::OptimError::InvalidProblem(_)
        ))
    ));
    let choice = maximize(&surrogate, &cb, &open, 0, &mut rng).expect("no random starts");
    assert_eq!(
        choice.starts,
        vbo::acquisition::BEST_STARTS.min(surrogate.training.len())
    );
    // From the evaluated policies SLSQP still finds the bump at (0.8, 0.2).
    assert!((choice.z[0] - 0.8).abs() < 1e-3 && (choice.z[1] - 0.2).abs() < 1e-3);
}

/// Only feasible evaluated policies seed SLSQP: of `tilted`'s three, (0.7,
/// 0.1) breaks z₁ ≤ z₂, so without random restarts two starts run.
#[test]
fn infeasible_evaluated_policies_are_not_starts() {
    let surrogate = tilted();
    let problem = above_the_diagonal();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let choice = maximize(
        &surrogate,
        &Criterion::Cb { kappa: 0.0 },
        &problem,
        0,
        &mut rng,
    )
    .expect("maximizes");
    assert_eq!(choice.starts, 2);
    assert!(choice.z[0] <= choice.z[1]);
}
