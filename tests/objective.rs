//! The synthetic objectives against their published optima, and their noise
//! against their stated std.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vbo::objective::{Branin, Hartmann3, Objective, ObjectiveSpec, TwoMinima};

fn sample_std(objective: &dyn Objective, theta: &[f64], n: usize) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let costs: Vec<f64> = (0..n)
        .map(|_| objective.evaluate(theta, &mut rng).expect("trial").cost)
        .collect();
    let mean = costs.iter().sum::<f64>() / n as f64;
    let var = costs.iter().map(|c| (c - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, var.sqrt())
}

#[test]
fn hartmann3_has_its_published_minimum() {
    let x = [0.114614, 0.555649, 0.852547];
    assert!(
        (Hartmann3::mean(&x) + 3.86278).abs() < 1e-5,
        "{}",
        Hartmann3::mean(&x)
    );
    // Noise is large at the minimum, small for x1 > 0.8.
    assert!(Hartmann3::std(&x) > 0.45);
    assert!(Hartmann3::std(&[0.85, 0.5, 0.5]) < 0.07);
    assert!(Hartmann3::std(&[0.95, 0.5, 0.5]) < 0.06);
}

#[test]
fn branin_has_three_equal_minima_of_different_risk() {
    let mut stds = Vec::new();
    for m in Branin::MINIMA {
        assert!(
            (Branin::mean(&m) - 0.397887).abs() < 1e-5,
            "{m:?}: {}",
            Branin::mean(&m)
        );
        stds.push(Branin::std(&m));
    }
    assert!(
        stds[0] < 0.2 && stds[1] > 0.5 && stds[1] < 0.9 && stds[2] > 1.8,
        "{stds:?}"
    );
}

#[test]
fn two_minima_has_equal_means_and_different_noise() {
    let m = |x: f64| TwoMinima.truth(&[x]).expect("1-D").mean;
    let s = |x: f64| TwoMinima.truth(&[x]).expect("1-D").std;
    // Find the minima by a fine grid on each side of the basin boundary.
    let argmin = |lo: f64, hi: f64| {
        (0..=100_000)
            .map(|i| lo + (hi - lo) * i as f64 / 100_000.0)
            .fold((f64::NAN, f64::INFINITY), |(bx, bm), x| {
                if m(x) < bm {
                    (x, m(x))
                } else {
                    (bx, bm)
                }
            })
    };
    let (left, ml) = argmin(0.0, TwoMinima::BASIN_BOUNDARY);
    let (right, mr) = argmin(TwoMinima::BASIN_BOUNDARY, 1.0);
    assert!((ml - mr).abs() < 1e-9, "{ml} vs {mr}");
    assert!((left - TwoMinima::LOW_NOISE_MINIMUM).abs() < 1e-3);
    assert!((right - TwoMinima::HIGH_NOISE_MINIMUM).abs() < 1e-3);
    assert!(s(right) > 8.0 * s(left), "{} vs {}", s(left), s(right));
}

#[test]
fn trials_follow_the_stated_distribution() {
    for (objective, theta) in [
        (&TwoMinima as &dyn Objective, vec![0.75]),
        (&Hartmann3, vec![0.2, 0.5, 0.8]),
        (&Branin, vec![9.42478, 2.475]),
    ] {
        let truth = objective.truth(&theta).expect("known");
        let (mean, std) = sample_std(objective, &theta, 20_000);
        assert!(
            (mean - truth.mean).abs() < 4.0 * truth.std / (20_000f64).sqrt(),
            "{}",
            objective.name()
        );
        assert!(
            (std / truth.std - 1.0).abs() < 0.03,
            "{}: {std} vs {}",
            objective.name(),
            truth.std
        );
    }
}

#[test]
fn same_stream_same_cost_and_bad_policies_are_errors() {
    let mut a = ChaCha8Rng::seed_from_u64(5);
    let mut b = ChaCha8Rng::seed_from_u64(5);
    let ca = Branin.evaluate(&[1.0, 2.0], &mut a).expect("trial").cost;
    let cb = Branin.evaluate(&[1.0, 2.0], &mut b).expect("trial").cost;
    assert_eq!(ca.to_bits(), cb.to_bits());
    assert!(Branin.evaluate(&[11.0, 2.0], &mut a).is_err());
    assert!(Branin.evaluate(&[f64::NAN, 2.0], &mut a).is_err());
    assert!(Hartmann3.evaluate(&[0.5, 0.5], &mut a).is_err());
    assert!(ObjectiveSpec::TwoMinima {
        failure_rate: Default::default(),
    }
    .build()
    .is_ok());
}

/// An objective whose trials return NaN: the runner must refuse the cost.
struct Broken;

impl Objective for Broken {
    fn name(&self) -> &'static str {
        "broken"
    }
    fn domain(&self) -> Vec<(f64, f64)> {
        vec![(0.0, 1.0)]
    }
    fn evaluate(
        &self,
        _: &[f64],
        _: &mut ChaCha8Rng,
    ) -> Result<vbo::objective::Trial, vbo::objective::ObjectiveError> {
        Ok(vbo::objective::Trial {
            cost: f64::NAN,
            extras: Vec::new(),
        })
    }
}

#[test]
fn a_non_finite_cost_from_an_objective_is_refused() {
    let err = vbo::experiment::run_trial(&Broken, 1, 4, &[0.5]).expect_err("NaN refused");
    let msg = err.to_string();
    assert!(
        msg.contains("trial 5") && msg.contains("non-finite cost"),
        "{msg}"
    );
}
