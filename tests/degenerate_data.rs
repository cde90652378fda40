//! Data that breaks naive GP code: duplicated inputs, a constant cost,
//! N = 2, costs of magnitude 1e6. Each fits (or is refused with a clear
//! error), never panics, and never predicts NaN.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vbo::surrogate::fit::{DataError, FitSettings};
use vbo::surrogate::gp::{Gp, GpError};
use vbo::surrogate::kernel::SquaredExponential;
use vbo::surrogate::model::{Model, ModelError, OriginalPrediction, SurrogateKind};
use vbo::surrogate::prior::Priors;
use vbo::surrogate::vhgp::{Vhgp, VhgpError};
use vbo::surrogate::Surrogate;

fn fit(kind: SurrogateKind, x: &[Vec<f64>], y: &[f64]) -> Result<Model, ModelError> {
    let d = x.first().map_or(1, Vec::len);
    let names = (0..d).map(|i| format!("t{i}")).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    Model::fit(
        kind,
        names,
        &vec![(0.0, 1.0); d],
        Vec::new(),
        x,
        y,
        &FitSettings::default(),
        &mut rng,
    )
}

fn finite(p: &OriginalPrediction) -> bool {
    [
        p.mean,
        p.var,
        p.std,
        p.latent_mean,
        p.latent_var,
        p.noise_log_mean,
        p.noise_log_var,
    ]
    .iter()
    .all(|v| v.is_finite())
        && p.var >= 0.0
        && p.latent_var >= 0.0
        && p.noise_log_var >= 0.0
}

/// Fits both surrogates and checks predictions on a grid; returns the
/// models.
fn fits_and_predicts_finite(x: &[Vec<f64>], y: &[f64]) -> Vec<Model> {
    [SurrogateKind::Vhgp, SurrogateKind::Gp]
        .into_iter()
        .map(|kind| {
            let model = fit(kind, x, y).unwrap_or_else(|e| panic!("{kind:?} failed: {e}"));
            let d = x[0].len();
            for i in 0..=20 {
                let theta = vec![i as f64 / 20.0; d];
                let p = model.predict(&theta);
                assert!(finite(&p), "{kind:?} at {theta:?}: {p:?}");
            }
            model
        })
        .collect()
}

#[test]
fn duplicated_inputs_fit() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let base: Vec<f64> = (0..6).map(|_| rng.gen::<f64>()).collect();
    let x: Vec<Vec<f64>> = base
        .iter()
        .flat_map(|&v| std::iter::repeat_n(vec![v], 4))
        .collect();
    let y: Vec<f64> = x
        .iter()
        .map(|t| (4.0 * t[0]).sin() + 0.1 * rng.gen::<f64>())
        .collect();
    // At each replicated input the predicted mean is near the average of
    // its four costs (their noise is 0.1·U(0, 1): std 0.029, so the
    // average's is 0.014), computed here by hand.
    for model in fits_and_predicts_finite(&x, &y) {
        for (k, &v) in base.iter().enumerate() {
            let average = y[4 * k..4 * k + 4].iter().sum::<f64>() / 4.0;
            let p = model.predict(&[v]);
            assert!(
                (p.mean - average).abs() < 0.05,
                "{:?} at {v}: mean {} vs the replicates' average {average}",
                model.kind(),
                p.mean
            );
        }
    }
    // Exact duplicates of input and cost: the noise can shrink to nothing,
    // and the fit then reproduces the costs.
    let y_exact: Vec<f64> = x.iter().map(|t| (4.0 * t[0]).sin()).collect();
    for model in fits_and_predicts_finite(&x, &y_exact) {
        for &v in &base {
            let p = model.predict(&[v]);
            let truth = (4.0 * v).sin();
            assert!(
                (p.mean - truth).abs() < 1e-2 && p.std < 0.1,
                "{:?} at {v}: {} ± {} vs the exact cost {truth}",
                model.kind(),
                p.mean,
                p.std
            );
        }
    }
}

#[test]
fn constant_cost_fits_and_predicts_the_constant() {
    let x: Vec<Vec<f64>> = (0..10)
        .map(|i| vec![i as f64 / 9.0, (i * 7 % 10) as f64 / 9.0])
        .collect();
    let y = vec![3.25; 10];
    for model in fits_and_predicts_finite(&x, &y) {
        let p = model.predict(&[0.4, 0.6]);
        assert!(
            (p.mean - 3.25).abs() < 1e-3,
            "{:?}: mean {}",
            model.kind(),
            p.mean
        );
    }
}

#[test]
fn two_points_fit() {
    for model in fits_and_predicts_finite(&[vec![0.2], vec![0.7]], &[1.0, 2.0]) {
        // The data's order is kept, and between the points the mean stays
        // within the costs (to a tenth of their difference).
        let (a, b) = (model.predict(&[0.2]).mean, model.predict(&[0.7]).mean);
        assert!(a < b, "{:?}: {a} vs {b}", model.kind());
        for i in 0..=10 {
            let m = model.predict(&[0.2 + 0.05 * i as f64]).mean;
            assert!((0.9..=2.1).contains(&m), "{:?}: mean {m}", model.kind());
        }
    }
}

#[test]
fn costs_of_magnitude_a_million_fit_in_scale() {
    let x: Vec<Vec<f64>> = (0..15).map(|i| vec![i as f64 / 14.0]).collect();
    let y: Vec<f64> = x.iter().map(|t| 1e6 + 2e5 * (3.0 * t[0]).sin()).collect();
    for model in fits_and_predicts_finite(&x, &y) {
        let p = model.predict(&[0.5]);
        let truth = 1e6 + 2e5 * 1.5_f64.sin();
        assert!(
            (p.mean - truth).abs() < 1e-2 * 2e5,
            "{:?}: mean {} vs {truth}",
            model.kind(),
            p.mean
        );
    }
}

#[test]
fn bad_data_is_refused_with_a_clear_error() {
    let x = vec![vec![0.1], vec![0.5], vec![0.9]];
    let err = fit(SurrogateKind::Vhgp, &x, &[1.0, f64::NAN, 2.0]).expect_err("NaN cost");
    assert!(
        matches!(
            err,
            ModelError::Data(DataError::NonFiniteCost { row: 1, .. })
        ),
        "{err}"
    );
    assert!(err.to_string().contains("row 1"), "{err}");

    let err = fit(SurrogateKind::Gp, &x, &[1.0, f64::INFINITY, 2.0]).expect_err("infinite cost");
    assert!(
        matches!(
            err,
            ModelError::Data(DataError::NonFiniteCost { row: 1, .. })
        ),
        "{err}"
    );

    let err = fit(SurrogateKind::Vhgp, &x[..1], &[1.0]).expect_err("one point");
    assert!(
        matches!(err, ModelError::Data(DataError::TooFew(1))),
        "{err}"
    );

    let ragged = vec![vec![0.1], vec![0.5, 0.2], vec![0.9]];
    let err = fit(SurrogateKind::Vhgp, &ragged, &[1.0, 2.0, 3.0]).expect_err("ragged");
    assert!(
        matches!(
            err,
            ModelError::Data(DataError::Ragged {
                row: 1,
                got: 2,
                expected: 1
            })
        ),
        "{err}"
    );

    let err = fit(SurrogateKind::Vhgp, &x, &[1.0, 2.0]).expect_err("length mismatch");
    assert!(
        matches!(err, ModelError::Data(DataError::LengthMismatch { .. })),
        "{err}"
    );

    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let err = Model::fit(
        SurrogateKind::Gp,
        vec!["a".into()],
        &[(1.0, 1.0)],
        Vec::new(),
        &x,
        &[1.0, 2.0, 3.0],
        &FitSettings::default(),
        &mut rng,
    )
    .expect_err("empty range");
    assert!(matches!(err, ModelError::Bounds { .. }), "{err}");

    let err = Model::fit(
        SurrogateKind::Gp,
        vec!["a".into(), "b".into()],
        &[(0.0, 1.0)],
        Vec::new(),
        &x,
        &[1.0, 2.0, 3.0],
        &FitSettings::default(),
        &mut rng,
    )
    .expect_err("two names, one column");
    assert!(
        matches!(err, ModelError::NameCount { names: 2, dim: 1 }),
        "{err}"
    );
}

/// The jitter escalation: from `BASE_JITTER` up by tenfold steps to
/// `MAX_JITTER` inclusive, 1e-8, 1e-7, …, 1e-2, and nothing beyond (a
/// matrix that needs more is a rejected point, not a larger jitter).
#[test]
fn the_jitter_escalates_tenfold_from_the_base_to_the_largest() {
    use vbo::surrogate::fit::{jitters, BASE_JITTER, MAX_JITTER};
    // At most 100, so that a sequence that never ends fails here instead of
    // hanging.
    let steps: Vec<f64> = jitters().take(100).collect();
    let expected = [1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2];
    assert_eq!(steps.len(), expected.len(), "{steps:?}");
    for (got, want) in steps.iter().zip(expected) {
        assert!((got / want - 1.0).abs() < 1e-12, "{steps:?}");
    }
    assert_eq!((BASE_JITTER, MAX_JITTER), (1e-8, 1e-2));
}

/// A VHGP built from saved parts (a model file's) keeps them, and refuses
/// each part that does not fit the data as a parameter error, rather than
/// fail later as a singular matrix or predict from a wrong kernel.
#[test]
fn a_vhgp_from_bad_parts_is_refused_part_by_part() {
    let x = vec![vec![0.1], vec![0.5], vec![0.9]];
    let y = [1.0, 2.0, 1.5];
    let se =
        |variance: f64, l: &[f64]| SquaredExponential::new(variance, l.to_vec()).expect("a kernel");
    // k_f's variance differs from k_g's, so σ_f below is seen to be k_f's.
    let build = |kf: &[f64], kg: &[f64], lambda: &[f64], mu0: f64, jitter: f64| {
        Vhgp::from_parts(
            &x,
            &y,
            se(2.25, kf),
            se(1.0, kg),
            mu0,
            lambda.to_vec(),
            jitter,
            Priors::None,
        )
    };
    let good = [0.5, 0.6, 0.7];
    let v = build(&[0.3], &[0.4], &good, -2.0, 1e-8).expect("good parts");
    // It reports back the parts it was built from.
    assert_eq!(v.kf(), &se(2.25, &[0.3]));
    assert_eq!(v.kg(), &se(1.0, &[0.4]));
    assert_eq!((v.mu0(), v.jitter()), (-2.0, 1e-8));
    assert_eq!(v.lambda(), &good);
    assert_eq!(v.targets(), &y);
    assert_eq!(v.priors(), &Priors::None);
    // σ_f, which scales EI's ξ, is k_f's, not k_g's or 1.
    assert_eq!(v.cost_signal_std(), 1.5);
    // No jitter at all is allowed: it is what a model file may hold.
    assert!(build(&[0.3], &[0.3], &good, -2.0, 0.0).is_ok());
    let refused = [
        (
            "k_f of two length scales",
            build(&[0.3, 0.3], &[0.3], &good, -2.0, 1e-8),
        ),
        (
            "k_g of two length scales",
            build(&[0.3], &[0.3, 0.3], &good, -2.0, 1e-8),
        ),
        (
            "two λ for three points",
            build(&[0.3], &[0.3], &good[..2], -2.0, 1e-8),
        ),
        ("λ = 0", build(&[0.3], &[0.3], &[0.5, 0.0, 0.7], -2.0, 1e-8)),
        (
            "λ < 0",
            build(&[0.3], &[0.3], &[0.5, -1.0, 0.7], -2.0, 1e-8),
        ),
        (
            "λ = ∞",
            build(&[0.3], &[0.3], &[0.5, f64::INFINITY, 0.7], -2.0, 1e-8),
        ),
        (
            "λ = NaN",
            build(&[0.3], &[0.3], &[0.5, f64::NAN, 0.7], -2.0, 1e-8),
        ),
        ("μ₀ = NaN", build(&[0.3], &[0.3], &good, f64::NAN, 1e-8)),
        ("μ₀ = ∞", build(&[0.3], &[0.3], &good, f64::INFINITY, 1e-8)),
        (
            "jitter = ∞",
            build(&[0.3], &[0.3], &good, -2.0, f64::INFINITY),
        ),
        ("jitter < 0", build(&[0.3], &[0.3], &good, -2.0, -1e-8)),
    ];
    for (what, got) in refused {
        assert!(
            matches!(&got, Err(VhgpError::Parameters(_))),
            "{what}: {got:?}"
        );
    }
}

/// The GP's counterpart: from saved parts it keeps them and refuses a
/// kernel of the wrong dimension, a noise variance that is not positive and
/// finite, or a jitter that is negative or infinite.
#[test]
fn a_gp_from_bad_parts_is_refused_part_by_part() {
    let x = vec![vec![0.1], vec![0.5], vec![0.9]];
    let y = [1.0, 2.0, 1.5];
    let build = |l: &[f64], noise: f64, jitter: f64| {
        let kernel = SquaredExponential::new(2.25, l.to_vec()).expect("a kernel");
        Gp::from_parts(&x, &y, kernel, noise, jitter, Priors::None)
    };
    let g = build(&[0.3], 0.04, 1e-8).expect("good parts");
    assert_eq!((g.noise_variance(), g.jitter()), (0.04, 1e-8));
    assert_eq!(g.cost_signal_std(), 1.5);
    assert_eq!((g.targets(), g.priors()), (&y[..], &Priors::None));
    // A point of the wrong dimension predicts NaN (the trait has no error
    // channel), with a gradient of the point's length.
    let (p, grad) = g.predict_with_gradient(&[0.1, 0.2]);
    assert!(p.latent_mean.is_nan() && p.latent_var.is_nan(), "{p:?}");
    assert_eq!(grad.latent_mean.len(), 2);
    assert!(g.predict(&[0.1, 0.2]).latent_mean.is_nan());
    assert!(g.predict_with_gradient(&[0.1]).0.latent_mean.is_finite());
    assert!(build(&[0.3], 0.04, 0.0).is_ok());
    let refused = [
        ("two length scales", build(&[0.3, 0.3], 0.04, 1e-8)),
        ("noise 0", build(&[0.3], 0.0, 1e-8)),
        ("noise < 0", build(&[0.3], -0.04, 1e-8)),
        ("noise ∞", build(&[0.3], f64::INFINITY, 1e-8)),
        ("noise NaN", build(&[0.3], f64::NAN, 1e-8)),
        ("jitter ∞", build(&[0.3], 0.04, f64::INFINITY)),
        ("jitter < 0", build(&[0.3], 0.04, -1e-8)),
    ];
    for (what, got) in refused {
        assert!(
            matches!(&got, Err(GpError::Hyperparameters(_))),
            "{what}: {got:?}"
        );
    }
}

/// A parameter space that cannot be written or fitted is refused before
/// any fit, with the error that names what is wrong: names that are blank,
/// repeated or would break the CSV columns they head, a bound count that
/// does not match the data, a box that is empty, unbounded or too wide to
/// scale, and a constraint of the wrong length or with a non-finite
/// coefficient.
#[test]
fn a_malformed_parameter_space_is_refused_by_name() {
    use vbo::surrogate::model::LinearConstraint;
    let x = vec![
        vec![0.1, 0.2],
        vec![0.5, 0.9],
        vec![0.8, 0.4],
        vec![0.3, 0.6],
    ];
    let y = [1.0, 2.0, 0.5, 1.5];
    let ok_bounds = [(0.0, 1.0), (0.0, 1.0)];
    let attempt = |names: &[&str], bounds: &[(f64, f64)], constraints: Vec<LinearConstraint>| {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        Model::fit(
            SurrogateKind::Gp,
            names.iter().map(|n| (*n).to_owned()).collect(),
            bounds,
            constraints,
            &x,
            &y,
            &FitSettings::default(),
            &mut rng,
        )
    };
    attempt(&["a", "b"], &ok_bounds, Vec::new()).expect("a well-formed space fits");
    for names in [
        ["", "b"],
        ["a", "  "],
        ["a", "a"],
        ["a,1", "b"],
        ["a", "b\""],
        ["a\nz", "b"],
        ["a", "b\r"],
    ] {
        match attempt(&names, &ok_bounds, Vec::new()) {
            Err(ModelError::BadName(name)) => assert!(names.contains(&name.as_str())),
            other => panic!("{names:?}: {other:?}"),
        }
    }
    match attempt(&["a", "b"], &ok_bounds[..1], Vec::new()) {
        Err(ModelError::BoundCount { bounds: 1, dim: 2 }) => {}
        other => panic!("one bound: {other:?}"),
    }
    for bad in [
        (1.0, 0.0),
        (f64::NEG_INFINITY, 1.0),
        (0.0, f64::NAN),
        (-1e308, 1e308),
    ] {
        match attempt(&["a", "b"], &[(0.0, 1.0), bad], Vec::new()) {
            Err(ModelError::Bounds { name, lower, upper }) => {
                assert_eq!(name, "b");
                assert_eq!(lower.to_bits(), bad.0.to_bits());
                assert_eq!(upper.to_bits(), bad.1.to_bits());
            }
            other => panic!("{bad:?}: {other:?}"),
        }
    }
    let fine = LinearConstraint {
        a: vec![1.0, -1.0],
        b: 0.5,
    };
    for (a, b) in [
        (vec![1.0], 0.0),
        (vec![1.0, f64::NAN], 0.0),
        (vec![1.0, 1.0], f64::INFINITY),
    ] {
        match attempt(
            &["a", "b"],
            &ok_bounds,
            vec![fine.clone(), LinearConstraint { a, b }],
        ) {
            Err(ModelError::Constraint { index: 1, dim: 2 }) => {}
            other => panic!("{other:?}"),
        }
    }
}
