//! Maximizing a criterion over the policy box (Algorithm 1's
//! `argmax_θ S(θ)`), and the runtime risk adjustment: a CB-maximizing policy
//! per κ with no new trials (eq. 19, section III.B), or one maximizing the
//! risk bound that keeps noise and ignorance apart ([`SelectionRule`]).
//!
//! SLSQP runs from uniformly random starts (25 in the paper) plus the
//! [`BEST_STARTS`] evaluated policies that score best, all inside the box
//! and the linear constraints `A z ≤ b` of the model-space problem. EI is
//! maximized through `ln EI` ([`Acquisition::objective`]), which keeps a
//! slope where EI itself underflows, so starts far from the data still move.

use rand::Rng;

use super::{Acquisition, AcquisitionError, Criterion, Exclusion, SelectionRule, Spread};
use crate::optim::{self, OptimError, Slsqp};
use crate::surrogate::Surrogate;

/// How many of the best-scoring evaluated policies are added as starts.
pub const BEST_STARTS: usize = 3;

/// The outcome of [`maximize`].
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    /// The maximizing policy, in model space.
    pub z: Vec<f64>,
    /// The criterion's value there (EI in model cost units, or CB).
    pub score: f64,
    /// What was maximized: `ln EI` for EI and ERI, CB for CB.
    pub objective: f64,
    /// How many SLSQP starts ran (evaluated policies plus random).
    pub starts: usize,
    /// How many of them failed (an error or an infeasible end point).
    pub failed: usize,
}

/// One selection of [`select_cb`] or [`select_by`].
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    pub kappa: f64,
    /// The maximizing policy, in model space.
    pub z: Vec<f64>,
    /// `E[Ĵ*] = a*` there, in model space.
    pub mean: f64,
    /// `s* = √V[Ĵ*]` there, in model space.
    pub std: f64,
    /// The noise std `√exp(μ* + σ*²/2)` there (risk), in model space.
    pub noise_std: f64,
    /// The latent std `c*` there (ignorance), in model space.
    pub latent_std: f64,
    /// The rule's score: `CB = −mean − κ std`, or the risk bound
    /// `−mean − κ noise_std − λ latent_std`.
    pub score: f64,
    /// How many starts failed.
    pub failed: usize,
}

/// Maximizes `criterion` on `surrogate` over `problem` (model-space box and
/// linear constraints) from `restarts` uniformly random starts drawn from
/// `rng` plus the [`BEST_STARTS`] best evaluated policies.
pub fn maximize<R: Rng + ?Sized>(
    surrogate: &dyn Surrogate,
    criterion: &Criterion,
    problem: &Slsqp,
    restarts: usize,
    rng: &mut R,
) -> Result<Choice, AcquisitionError> {
    check_problem(surrogate, problem)?;
    let acquisition = Acquisition::new(surrogate, criterion)?;
    let random = random_starts(problem, restarts, rng)?;
    run(&acquisition, problem, &random, rng)
}

/// [`maximize`] with every criterion penalized around pending policies
/// (EI, ERI and the risk EI times the local penalties, CB and the risk
/// bound through a softplus times them; see [`super::penalty`]): a batch's
/// member after the first.
pub fn maximize_excluding<R: Rng + ?Sized>(
    surrogate: &dyn Surrogate,
    criterion: &Criterion,
    problem: &Slsqp,
    restarts: usize,
    exclusions: Vec<Exclusion>,
    rng: &mut R,
) -> Result<Choice, AcquisitionError> {
    check_problem(surrogate, problem)?;
    let acquisition = Acquisition::new(surrogate, criterion)?.excluding(exclusions);
    let random = random_starts(problem, restarts, rng)?;
    run(&acquisition, problem, &random, rng)
}

/// For each κ, the policy maximizing CB (eq. 19) and its predicted mean and
/// std, all in model space. Every κ uses the same random starts, so the
/// selections differ only through κ.
pub fn select_cb<R: Rng + ?Sized>(
    surrogate: &dyn Surrogate,
    problem: &Slsqp,
    kappas: &[f64],
    restarts: usize,
    rng: &mut R,
) -> Result<Vec<Selection>, AcquisitionError> {
    select_by(surrogate, problem, SelectionRule::Cb, kappas, restarts, rng)
}

/// For each κ, the policy maximizing `rule`'s criterion at κ, with its
/// predicted mean, std and the std's two parts, all in model space. Every
/// κ uses the same random starts, so the selections differ only through κ.
pub fn select_by<R: Rng + ?Sized>(
    surrogate: &dyn Surrogate,
    problem: &Slsqp,
    rule: SelectionRule,
    kappas: &[f64],
    restarts: usize,
    rng: &mut R,
) -> Result<Vec<Selection>, AcquisitionError> {
    check_problem(surrogate, problem)?;
    let random = random_starts(problem, restarts, rng)?;
    kappas
        .iter()
        .map(|&kappa| {
            let acquisition = Acquisition::new(surrogate, &rule.criterion(kappa))?;
            let choice = run(&acquisition, problem, &random, rng)?;
            let p = surrogate.predict(&choice.z);
            let (noise_std, latent_std) = Spread::of(&p);
            Ok(Selection {
                kappa,
                mean: p.mean(),
                std: p.variance().max(0.0).sqrt(),
                noise_std,
                latent_std,
                score: choice.score,
                failed: choice.failed,
                z: choice.z,
            })
        })
        .collect()
}

fn check_problem(surrogate: &dyn Surrogate, problem: &Slsqp) -> Result<(), AcquisitionError> {
    if problem.dim() != surrogate.dim() {
        return Err(AcquisitionError::Dimension {
            what: "the optimization problem",
            expected: surrogate.dim(),
            got: problem.dim(),
        });
    }
    Ok(())
}

pub(super) fn random_starts<R: Rng + ?Sized>(
    problem: &Slsqp,
    restarts: usize,
    rng: &mut R,
) -> Result<Vec<Vec<f64>>, AcquisitionError> {
    if restarts > 0
        && problem
            .lower()
            .iter()
            .chain(problem.upper())
            .any(|v| !v.is_finite())
    {
        return Err(
            OptimError::InvalidProblem("random starts need a finite box".to_owned()).into(),
        );
    }
    Ok((0..restarts)
        .map(|_| optim::uniform_start(problem, rng))
        .collect())
}

/// SLSQP from the best evaluated policies, then from `random`.
fn run<R: Rng + ?Sized>(
    acquisition: &Acquisition<'_>,
    problem: &Slsqp,
    random: &[Vec<f64>],
    rng: &mut R,
) -> Result<Choice, AcquisitionError> {
    let mut starts = best_evaluated(acquisition, problem);
    starts.extend_from_slice(random);
    let negated = |z: &[f64], g: &mut [f64]| match acquisition.objective(z, g) {
        Ok(value) => {
            g.iter_mut().for_each(|g| *g = -*g);
            -value
        }
        // NaN makes optim stop this start and count it as failed.
        Err(_) => f64::NAN,
    };
    let outcome = optim::multistart(problem, negated, &starts, 0, rng)?;
    let z = into_feasible(problem, outcome.best.x);
    let mut scratch = vec![0.0; z.len()];
    Ok(Choice {
        score: acquisition.score(&z)?,
        objective: acquisition.objective(&z, &mut scratch)?,
        z,
        starts: outcome.starts,
        failed: outcome.failed,
    })
}

/// The feasible evaluated policies with the highest objective, best first
/// (ties to the earlier row), at most [`BEST_STARTS`].
fn best_evaluated(acquisition: &Acquisition<'_>, problem: &Slsqp) -> Vec<Vec<f64>> {
    let mut scratch = vec![0.0; problem.dim()];
    let feasible = acquisition
        .surrogate()
        .training_inputs()
        .iter()
        .filter(|z| z.len() == problem.dim() && problem.violation(z) <= 0.0);
    best_starts(feasible, |z| {
        acquisition.objective(z, &mut scratch).unwrap_or(f64::NAN)
    })
}

/// The [`BEST_STARTS`] of `policies` with the highest finite `score`, best
/// first (ties to the earlier policy).
pub(super) fn best_starts<'a>(
    policies: impl IntoIterator<Item = &'a Vec<f64>>,
    mut score: impl FnMut(&[f64]) -> f64,
) -> Vec<Vec<f64>> {
    let mut ranked: Vec<(f64, &Vec<f64>)> = policies
        .into_iter()
        .map(|z| (score(z), z))
        .filter(|(v, _)| v.is_finite())
        .collect();
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    ranked
        .into_iter()
        .take(BEST_STARTS)
        .map(|(_, z)| z.clone())
        .collect()
}

/// SLSQP meets the linear constraints only to its tolerance (1e-8 by
/// default), while a selected policy must satisfy them: a point that
/// violates some is moved onto the violated half-spaces (by alternating
/// orthogonal projections, each 1e-12 inside, then clipped to the box).
/// The move is of the size of the tolerance, so the score barely changes.
pub(super) fn into_feasible(problem: &Slsqp, mut z: Vec<f64>) -> Vec<f64> {
    for _ in 0..50 {
        if problem.violation(&z) <= 0.0 {
            break;
        }
        for c in problem.linear() {
            let excess = c.violation(&z) + 1e-12 * (1.0 + c.b.abs());
            let norm2: f64 = c.a.iter().map(|a| a * a).sum();
            if excess > 0.0 && norm2 > 0.0 {
                for (z, a) in z.iter_mut().zip(&c.a) {
                    *z -= excess * a / norm2;
                }
            }
        }
        for (z, (lo, hi)) in z
            .iter_mut()
            .zip(problem.lower().iter().zip(problem.upper()))
        {
            *z = z.clamp(*lo, *hi);
        }
    }
    z
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point just outside `a·z ≤ b` lands the documented 1e-12 (1 + |b|)
    /// inside it: far enough that rounding cannot undo it, no farther, and
    /// the constraints it meets do not move it.
    #[test]
    fn an_infeasible_point_moves_just_inside() {
        let problem = Slsqp::new(vec![-10.0; 2], vec![10.0; 2])
            .and_then(|p| p.with_linear(vec![1.0, 2.0], 3.0))
            .expect("valid problem");
        let z = into_feasible(&problem, vec![1.0 + 1e-9, 1.0]);
        let inside = -problem.linear()[0].violation(&z);
        assert!(
            (inside - 4e-12).abs() < 0.5e-12,
            "{inside:e} inside, not 4e-12"
        );
        assert_eq!(into_feasible(&problem, vec![0.5, 0.5]), vec![0.5, 0.5]);

        // A satisfied constraint does not move the point.
        let slack = problem.with_linear(vec![1.0, 0.0], 5.0).expect("valid");
        let z = into_feasible(&slack, vec![1.0 + 1e-9, 1.0]);
        assert!(slack.violation(&z) <= 0.0);
        assert!(
            (z[0] - 1.0).abs() + (z[1] - 1.0).abs() < 2e-9,
            "moved to {z:?}"
        );

        // No point meets 0·z ≤ −1; it is not a direction to move in either.
        let never = Slsqp::new(vec![0.0; 2], vec![1.0; 2])
            .and_then(|p| p.with_linear(vec![0.0, 0.0], -1.0))
            .expect("valid problem");
        assert_eq!(into_feasible(&never, vec![0.25, 0.75]), vec![0.25, 0.75]);

        // z₂ ≤ z₁ − ½ from the origin: the projection leaves the box below,
        // the clamp brings it back, and the two alternate to (½, 0).
        let corner = Slsqp::new(vec![0.0; 2], vec![1.0; 2])
            .and_then(|p| p.with_linear(vec![-1.0, 1.0], -0.5))
            .expect("valid problem");
        let z = into_feasible(&corner, vec![0.0, 0.0]);
        assert!(corner.violation(&z) <= 0.0, "{z:?}");
        assert!((z[0] - 0.5).abs() < 1e-9 && z[1] == 0.0, "{z:?}");
    }
}
