//! Named sets of options applied over a scenario's own settings: `preset =
//! "vbo-plus"` (issue #17), what the comparison study found to make VBO
//! dependable beyond the paper's method.

use super::settings::{OptimizerSettings, Phase, Selection};
use crate::surrogate::fit::FlatFit;

/// A named set of options applied over a scenario's own settings
/// ([`OptimizerSettings::with_preset`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// The settings as written.
    #[default]
    None,
    /// What the comparison study found to make VBO dependable beyond the
    /// paper's method (STUDY.md, "vbo-plus"): the flat-fit guard
    /// ([`FlatFit::PreferStructure`]) and every `ei` phase run as the risk
    /// EI at [`PLUS_KAPPA`] with its ξ and ε ([`Selection::RiskEi`]).
    /// Latin-hypercube random phases were tried and left out: on the
    /// study's seeds 1-20 they raised the κ = 1.5 regret on Fig. 1 and
    /// Hartmann-3.
    VboPlus,
}

impl Preset {
    /// The scenario's spelling.
    pub fn name(self) -> &'static str {
        match self {
            Preset::None => "none",
            Preset::VboPlus => "vbo-plus",
        }
    }
}

/// The κ that `vbo-plus`'s risk EI aims at: the risk-averse κ = 1.5 that
/// the study's verdict reads, fixed before any `vbo-plus` run. The study
/// reports the other κ too, so what aiming at one κ costs there shows.
pub const PLUS_KAPPA: f64 = 1.5;

impl OptimizerSettings {
    /// The same settings with `preset`'s options applied over them (the
    /// phases' counts, the box and the failure policy stay).
    pub fn with_preset(&self, preset: Preset) -> Self {
        match preset {
            Preset::None => self.clone(),
            Preset::VboPlus => self
                .with_flat_fit(FlatFit::PreferStructure)
                .with_phases_mapped(plus_phase),
        }
    }
}

/// A phase as [`Preset::VboPlus`] runs it.
fn plus_phase(phase: &Phase) -> Phase {
    match phase.selection {
        Selection::Ei { xi, epsilon } => Phase {
            selection: Selection::RiskEi {
                kappa: PLUS_KAPPA,
                xi,
                epsilon,
            },
            ..*phase
        },
        _ => *phase,
    }
}
