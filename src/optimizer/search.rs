//! Where a phase's criterion is maximized: on the fitted surrogate, or on
//! its failure mixture when the model has a failure part (issue #17), and
//! beside pending trials (a batch, issue #19) on the surrogate's kriging
//! believer, every criterion with the pending policies' local penalties
//! ([`acquisition::penalty`]).

use rand::Rng;

use super::{model_space, AcquisitionSettings, BoError};
use crate::acquisition::mixture::{self, Mixture, MixtureImprovement, MixtureRiskImprovement};
use crate::acquisition::{self, Criterion, SelectionRule};
use crate::surrogate::model::Model;

/// The model-space policy maximizing `criterion` on `model`, with the
/// policies of `believed` (original units) pending. On a failure mixture
/// every criterion searches the mixture, built on the believer beside
/// pending trials ([`Mixture`]'s doc).
pub(super) fn maximize<R: Rng + ?Sized>(
    model: &Model,
    criterion: &Criterion,
    believed: &[Vec<f64>],
    settings: &AcquisitionSettings,
    rng: &mut R,
) -> Result<Vec<f64>, BoError> {
    let (restarts, nodes) = (settings.restarts, settings.nodes);
    let problem = model_space(model)?;
    let (believer, exclusions) = if believed.is_empty() {
        (None, Vec::new())
    } else {
        let believer = model
            .believer(believed)
            .map_err(|source| BoError::Pending {
                pending: believed.len(),
                source,
            })?;
        let believed_z: Vec<Vec<f64>> = believed.iter().map(|t| model.to_model_space(t)).collect();
        let exclusions = acquisition::exclusions(model.surrogate(), &believed_z);
        (Some(believer), exclusions)
    };
    let on_mixture = model.failures().map(|f| match &believer {
        Some(b) => Mixture::believing(model, f, b, believed),
        None => Mixture::fitted(model, f),
    });
    let z = match (on_mixture, *criterion) {
        (Some(m), Criterion::VhgpEi { xi, .. } | Criterion::GpEi { xi }) => {
            MixtureImprovement::new(&m, xi, nodes)?
                .excluding(exclusions)
                .maximize(&problem, restarts, rng)?
                .0
        }
        (Some(m), Criterion::Eri { kappa, xi0, nodes }) => {
            MixtureImprovement::eri(&m, kappa, xi0, nodes)?
                .excluding(exclusions)
                .maximize(&problem, restarts, rng)?
                .0
        }
        (Some(m), Criterion::RiskEi { kappa, xi }) => {
            MixtureRiskImprovement::new(&m, kappa, xi)?
                .excluding(exclusions)
                .maximize(&problem, restarts, rng)?
                .0
        }
        (Some(m), Criterion::Cb { kappa }) if !exclusions.is_empty() => {
            mixture::maximize_cb_excluding(&m, kappa, &exclusions, &problem, restarts, rng)?
        }
        (Some(m), Criterion::Cb { kappa }) => {
            let chosen =
                mixture::select_mixture(&m, &problem, SelectionRule::Cb, &[kappa], restarts, rng)?;
            chosen.into_iter().next().map_or_else(Vec::new, |c| c.z)
        }
        _ => match &believer {
            None => acquisition::maximize(model.surrogate(), criterion, &problem, restarts, rng)?.z,
            Some(b) => {
                acquisition::maximize_excluding(b, criterion, &problem, restarts, exclusions, rng)?
                    .z
            }
        },
    };
    Ok(z)
}
