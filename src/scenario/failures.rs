//! The `[failures]` section of a scenario: what a failed trial records.

use super::raw::{FailureKind, RawFailures};
use super::{ScenarioError, Validator};
use crate::optimizer::FailurePolicy;

impl Validator<'_> {
    /// The `[failures]` section: the policy and the one setting it takes.
    pub(super) fn failures(&mut self, raw: &RawFailures) -> Result<FailurePolicy, ScenarioError> {
        let kind = *raw.policy.get_ref();
        if kind != FailureKind::Retry {
            if let Some(v) = &raw.retries {
                return self.err(
                    "failures.retries",
                    v.span(),
                    "applies only to policy = \"retry\"",
                );
            }
        }
        if kind != FailureKind::Penalty {
            if let Some(v) = &raw.penalty {
                return self.err(
                    "failures.penalty",
                    v.span(),
                    "applies only to policy = \"penalty\"",
                );
            }
        }
        Ok(match kind {
            FailureKind::Stop => FailurePolicy::Stop,
            FailureKind::Skip => FailurePolicy::Skip,
            FailureKind::Retry => FailurePolicy::Retry {
                retries: match &raw.retries {
                    Some(v) => self.count("failures.retries", v)?,
                    None => 1,
                },
            },
            FailureKind::Penalty => match &raw.penalty {
                Some(v) => {
                    self.at("failures.penalty", v.span());
                    FailurePolicy::Penalty { cost: *v.get_ref() }
                }
                None => return self.err(
                    "failures.penalty",
                    raw.policy.span(),
                    "is required for policy = \"penalty\" (the cost recorded for a failed trial)",
                ),
            },
        })
    }
}
