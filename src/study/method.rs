//! The methods a study compares, each a variant of the scenario's settings.

use serde::{Deserialize, Serialize};

use super::{StudyError, KAPPAS};
use crate::acquisition::SelectionRule;
use crate::optimizer::{FailureModel, Preset, SurrogateKind};
use crate::scenario::{Report, Scenario};

/// How a run chooses its trials and fits its model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    Vbo,
    /// VBO with the options beyond the paper ([`Preset::VboPlus`]).
    #[serde(rename = "vbo-plus")]
    VboPlus,
    /// VBO with the failure mixture in the search and the selections
    /// (`[surrogate] failures = "mixture"`): on an objective that reports
    /// falls (the uBot), the study's judge of that part.
    #[serde(rename = "vbo-mixture")]
    VboMixture,
    /// [`Preset::VboPlus`] on the failure mixture: its risk EI phases
    /// search the mixture's risk EI
    /// ([`crate::acquisition::mixture::MixtureRiskImprovement`]), so the
    /// study can judge whether the preset should take the mixture.
    #[serde(rename = "vbo-plus-mixture")]
    VboPlusMixture,
    Bo,
    Random,
}

impl Method {
    /// Every method, in the canonical order.
    pub const ALL: [Method; 6] = [
        Method::Vbo,
        Method::VboPlus,
        Method::VboMixture,
        Method::VboPlusMixture,
        Method::Bo,
        Method::Random,
    ];

    pub fn name(&self) -> &'static str {
        match self {
            Method::Vbo => "vbo",
            Method::VboPlus => "vbo-plus",
            Method::VboMixture => "vbo-mixture",
            Method::VboPlusMixture => "vbo-plus-mixture",
            Method::Bo => "bo",
            Method::Random => "random",
        }
    }

    /// The scenario this method runs: same box, budget and acquisition
    /// settings, the study's κ values, and the method's surrogate and phases.
    pub fn variant(&self, scenario: &Scenario) -> Scenario {
        // The study scores selections against the truth; the scenario's
        // own fresh trials of each selection would only cost time.
        let report = Report {
            kappas: KAPPAS.to_vec(),
            trials: 0,
            selection: SelectionRule::Cb,
        };
        let settings = scenario.settings();
        let settings = match self {
            Method::Vbo => settings.with_surrogate_kind(SurrogateKind::Vhgp),
            Method::VboPlus => settings
                .with_surrogate_kind(SurrogateKind::Vhgp)
                .with_preset(Preset::VboPlus),
            Method::VboMixture => settings
                .with_surrogate_kind(SurrogateKind::Vhgp)
                .with_failures(FailureModel::Mixture),
            Method::VboPlusMixture => settings
                .with_surrogate_kind(SurrogateKind::Vhgp)
                .with_preset(Preset::VboPlus)
                .with_failures(FailureModel::Mixture),
            Method::Bo => settings.with_surrogate_kind(SurrogateKind::Gp),
            Method::Random => settings
                .with_surrogate_kind(SurrogateKind::Vhgp)
                .random_only(),
        };
        scenario.with_settings(settings).with_report(report)
    }
}

impl std::str::FromStr for Method {
    type Err = StudyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s.trim())
            .ok_or_else(|| StudyError::UnknownMethod(s.to_owned()))
    }
}
