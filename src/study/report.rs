//! The study's tables: one record type per CSV, read and written with the
//! same serializer so a merge of shards reproduces an unsharded study byte
//! for byte, and the bootstrap summary.
//!
//! Every table is sorted by (scenario, method, seed, κ, trial), with methods
//! in the order vbo, bo, random and κ in the order of [`super::KAPPAS`].

use std::collections::BTreeMap;
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::{Method, StudyError, KAPPAS};
use crate::experiment::write_atomically;

/// `runs.csv`: one row per run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub scenario: String,
    pub method: Method,
    pub seed: u64,
    pub trials: usize,
    /// The wall time of the attempt that finished the run (a resumed run
    /// counts only its last attempt), in seconds.
    pub wall_seconds: f64,
}

/// `metrics.csv`: one row per run and κ, the selected policy scored against
/// the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SelectionRecord {
    pub scenario: String,
    pub method: Method,
    pub seed: u64,
    pub kappa: f64,
    /// The selection rule: `cb` (eq. 19) or `risk:λ` (the risk bound);
    /// tables from before the rules hold eq. 19 only.
    #[serde(default = "eq19")]
    pub rule: String,
    /// The selected policy, its values joined by `;`.
    pub theta: String,
    pub true_mean: f64,
    pub true_std: f64,
    /// true_mean + κ·true_std.
    pub true_risk: f64,
    /// The true best risk for this κ.
    pub best_risk: f64,
    /// true_risk − best_risk.
    pub regret: f64,
    /// The model's E\[Ĵ*\] at the policy.
    pub pred_mean: f64,
    /// The model's √V\[Ĵ*\] (model uncertainty plus noise).
    pub pred_std: f64,
    /// pred_mean − true_mean.
    pub mean_error: f64,
    /// pred_std − true_std.
    pub std_error: f64,
    /// The model's noise std √exp(μ* + σ*²/2) at the policy (risk).
    #[serde(default)]
    pub pred_noise_std: f64,
    /// The model's latent std c* at the policy (ignorance).
    #[serde(default)]
    pub pred_latent_std: f64,
}

fn eq19() -> String {
    "cb".to_owned()
}

/// `convergence.csv`: the simple regret after each trial, per κ:
/// min over the policies tried so far of their true risk, minus the best.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConvergenceRecord {
    pub scenario: String,
    pub method: Method,
    pub seed: u64,
    pub kappa: f64,
    pub trial: usize,
    pub simple_regret: f64,
}

/// `summary.csv`: one row per (scenario, method, κ), over the seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryRecord {
    pub scenario: String,
    pub method: Method,
    pub kappa: f64,
    /// The selection rule (`cb` or `risk:λ`).
    #[serde(default = "eq19")]
    pub rule: String,
    pub runs: usize,
    pub regret_mean: f64,
    /// The 95% percentile-bootstrap interval of the mean regret.
    pub regret_lo: f64,
    pub regret_hi: f64,
    pub regret_median: f64,
    pub true_risk_mean: f64,
    pub abs_mean_error: f64,
    pub abs_std_error: f64,
    /// The mean simple regret after the last trial.
    pub final_simple_regret: f64,
}

/// Bootstrap resamples per interval.
pub(crate) const BOOTSTRAP_RESAMPLES: usize = 2000;
/// The bootstrap's seed (the same for every group, so a summary depends only
/// on the rows it summarizes).
pub(crate) const BOOTSTRAP_SEED: u64 = 95;

/// Where κ stands in [`KAPPAS`] (unknown κ sort last).
pub fn kappa_rank(kappa: f64) -> usize {
    KAPPAS
        .iter()
        .position(|k| *k == kappa)
        .unwrap_or(KAPPAS.len())
}

/// All five tables of a study (or of one shard, without the summary).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tables {
    pub runs: Vec<RunRecord>,
    pub metrics: Vec<SelectionRecord>,
    pub convergence: Vec<ConvergenceRecord>,
}

impl Tables {
    pub fn extend(&mut self, other: Tables) {
        self.runs.extend(other.runs);
        self.metrics.extend(other.metrics);
        self.convergence.extend(other.convergence);
    }

    /// Sorts every table into the canonical order.
    pub fn sort(&mut self) {
        self.runs
            .sort_by(|a, b| (&a.scenario, a.method, a.seed).cmp(&(&b.scenario, b.method, b.seed)));
        self.metrics.sort_by(|a, b| {
            (&a.scenario, a.method, a.seed, &a.rule, kappa_rank(a.kappa)).cmp(&(
                &b.scenario,
                b.method,
                b.seed,
                &b.rule,
                kappa_rank(b.kappa),
            ))
        });
        self.convergence.sort_by(|a, b| {
            (&a.scenario, a.method, a.seed, kappa_rank(a.kappa), a.trial).cmp(&(
                &b.scenario,
                b.method,
                b.seed,
                kappa_rank(b.kappa),
                b.trial,
            ))
        });
    }

    /// Writes `runs.csv`, `metrics.csv` and `convergence.csv` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<(), StudyError> {
        write_csv(&dir.join("runs.csv"), &self.runs)?;
        write_csv(&dir.join("metrics.csv"), &self.metrics)?;
        write_csv(&dir.join("convergence.csv"), &self.convergence)
    }

    /// Reads the three tables [`Tables::write`] wrote.
    pub fn read(dir: &Path) -> Result<Self, StudyError> {
        Ok(Self {
            runs: read_csv(&dir.join("runs.csv"))?,
            metrics: read_csv(&dir.join("metrics.csv"))?,
            convergence: read_csv(&dir.join("convergence.csv"))?,
        })
    }
}

/// Writes `rows` as a CSV with a header, atomically (an empty table is an
/// empty file: serde names the columns only through a row).
pub fn write_csv<T: Serialize>(path: &Path, rows: &[T]) -> Result<(), StudyError> {
    let csv_error = |e: csv::Error| StudyError::Csv {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let mut writer = csv::Writer::from_writer(Vec::new());
    for row in rows {
        writer.serialize(row).map_err(csv_error)?;
    }
    let bytes = writer.into_inner().map_err(|e| StudyError::Csv {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    write_atomically(path, &bytes).map_err(|e| StudyError::Csv {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Reads a CSV written by [`write_csv`]; an empty file is an empty table.
pub fn read_csv<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>, StudyError> {
    let csv_error = |e: csv::Error| StudyError::Csv {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let mut reader = csv::Reader::from_path(path).map_err(csv_error)?;
    reader
        .deserialize()
        .collect::<Result<Vec<T>, _>>()
        .map_err(csv_error)
}

/// The mean and the 95% percentile-bootstrap interval of the mean of `v`.
pub(crate) fn bootstrap_mean(v: &[f64]) -> (f64, f64, f64) {
    let n = v.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let mut means: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| (0..n).map(|_| v[rng.gen_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let lo = means[(0.025 * BOOTSTRAP_RESAMPLES as f64).floor() as usize];
    let hi = means[(0.975 * BOOTSTRAP_RESAMPLES as f64).ceil() as usize - 1];
    (mean, lo, hi)
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    sum / n as f64
}

/// The summary of sorted tables: per (scenario, method, rule, κ) over the
/// seeds.
pub fn summarize(tables: &Tables) -> Vec<SummaryRecord> {
    type Key = (String, Method, String, usize);
    let mut groups: BTreeMap<Key, Vec<&SelectionRecord>> = BTreeMap::new();
    for m in &tables.metrics {
        groups
            .entry((
                m.scenario.clone(),
                m.method,
                m.rule.clone(),
                kappa_rank(m.kappa),
            ))
            .or_default()
            .push(m);
    }
    let mut last: BTreeMap<(String, Method, u64, usize), f64> = BTreeMap::new();
    for c in &tables.convergence {
        last.insert(
            (c.scenario.clone(), c.method, c.seed, kappa_rank(c.kappa)),
            c.simple_regret,
        );
    }
    groups
        .into_iter()
        .map(|((scenario, method, rule, rank), rows)| {
            let regrets: Vec<f64> = rows.iter().map(|r| r.regret).collect();
            let (regret_mean, regret_lo, regret_hi) = bootstrap_mean(&regrets);
            let final_simple_regret = mean(
                rows.iter()
                    .filter_map(|r| last.get(&(scenario.clone(), method, r.seed, rank)).copied()),
            );
            SummaryRecord {
                kappa: rows[0].kappa,
                runs: rows.len(),
                regret_mean,
                regret_lo,
                regret_hi,
                regret_median: median(&regrets),
                true_risk_mean: mean(rows.iter().map(|r| r.true_risk)),
                abs_mean_error: mean(rows.iter().map(|r| r.mean_error.abs())),
                abs_std_error: mean(rows.iter().map(|r| r.std_error.abs())),
                final_simple_regret,
                scenario,
                method,
                rule,
            }
        })
        .collect()
}

/// Per seed, the regret of (`method`, `rule`) minus that of (`other`,
/// `other_rule`) at κ (the seeds both ran).
fn paired(
    metrics: &[SelectionRecord],
    scenario: &str,
    (method, rule): (Method, &str),
    (other, other_rule): (Method, &str),
    kappa: f64,
) -> Vec<f64> {
    let pick = |method: Method, rule: &str| {
        metrics
            .iter()
            .filter(|m| {
                m.scenario == scenario && m.method == method && m.rule == rule && m.kappa == kappa
            })
            .collect::<Vec<_>>()
    };
    let theirs = pick(other, other_rule);
    pick(method, rule)
        .into_iter()
        .filter_map(|v| {
            theirs
                .iter()
                .find(|o| o.seed == v.seed)
                .map(|o| v.regret - o.regret)
        })
        .collect()
}

/// A Markdown report of a summary, the paired differences between the
/// methods and the runs' wall times.
pub fn markdown(summary: &[SummaryRecord], tables: &Tables) -> String {
    let runs = &tables.runs;
    let mut out = String::new();
    let mut scenarios: Vec<&str> = summary.iter().map(|s| s.scenario.as_str()).collect();
    scenarios.dedup();
    for scenario in scenarios {
        out.push_str(&format!("## {scenario}\n\nMean regret of the selected policy (true mean + κ·std minus the true best) over the seeds, with 95% bootstrap intervals; lower is better.\n\n| method | runs |"));
        for k in KAPPAS {
            out.push_str(&format!(" κ = {k} |"));
        }
        out.push_str(" wall s/run |\n|---|---|");
        out.push_str(&"---|".repeat(KAPPAS.len() + 1));
        out.push('\n');
        for method in Method::ALL {
            let rows: Vec<&SummaryRecord> = summary
                .iter()
                .filter(|s| s.scenario == scenario && s.method == method && s.rule == "cb")
                .collect();
            let Some(first) = rows.first() else { continue };
            out.push_str(&format!("| {} | {} |", method.name(), first.runs));
            for k in KAPPAS {
                match rows.iter().find(|r| r.kappa == k) {
                    Some(r) => out.push_str(&format!(
                        " {:.4} [{:.4}, {:.4}] |",
                        r.regret_mean, r.regret_lo, r.regret_hi
                    )),
                    None => out.push_str(" – |"),
                }
            }
            let wall = mean(
                runs.iter()
                    .filter(|r| r.scenario == scenario && r.method == method)
                    .map(|r| r.wall_seconds),
            );
            out.push_str(&format!(" {wall:.2} |\n"));
        }
        paired_markdown(&mut out, summary, &tables.metrics, scenario, Method::Vbo);
        for base in [Method::VboPlus, Method::VboMixture, Method::VboPlusMixture] {
            paired_markdown(&mut out, summary, &tables.metrics, scenario, base);
        }
        rules_markdown(&mut out, summary, &tables.metrics, scenario);
        out.push_str("\n| method | rule | κ | mean abs error of predicted mean | mean abs error of predicted std | final simple regret |\n|---|---|---|---|---|---|\n");
        for r in summary.iter().filter(|s| s.scenario == scenario) {
            out.push_str(&format!(
                "| {} | {} | {} | {:.4} | {:.4} | {:.4} |\n",
                r.method.name(),
                r.rule,
                r.kappa,
                r.abs_mean_error,
                r.abs_std_error,
                r.final_simple_regret
            ));
        }
        out.push('\n');
    }
    out
}

/// The paired table of `base` against the other methods that ran on
/// `scenario` (`vbo` against `bo` and `random`; `vbo-plus` and
/// `vbo-mixture` against `vbo`, `bo` and `random`; `vbo-plus-mixture`
/// against each part alone too): `base`'s regret minus the other's per seed, its mean
/// with a 95% bootstrap interval and the seeds `base` was better on.
/// Nothing when `base` or every other method did not run.
fn paired_markdown(
    out: &mut String,
    summary: &[SummaryRecord],
    metrics: &[SelectionRecord],
    scenario: &str,
    base: Method,
) {
    let ran = |method: Method| {
        summary
            .iter()
            .any(|s| s.scenario == scenario && s.method == method)
    };
    if !ran(base) {
        return;
    }
    let (label, others): (&str, &[Method]) = match base {
        Method::Vbo => ("VBO", &[Method::Bo, Method::Random]),
        Method::VboPlusMixture => (
            base.name(),
            &[
                Method::VboPlus,
                Method::VboMixture,
                Method::Vbo,
                Method::Bo,
                Method::Random,
            ],
        ),
        _ => (base.name(), &[Method::Vbo, Method::Bo, Method::Random]),
    };
    if !others.iter().any(|&m| ran(m)) {
        return;
    }
    out.push_str(&format!("\nPaired by seed: {label}'s regret minus the other method's (negative: {label} better), mean [95% bootstrap interval] and how many seeds {label} was better on.\n\n| versus |"));
    for k in KAPPAS {
        out.push_str(&format!(" κ = {k} |"));
    }
    out.push_str("\n|---|");
    out.push_str(&"---|".repeat(KAPPAS.len()));
    out.push('\n');
    for &other in others.iter().filter(|&&m| ran(m)) {
        out.push_str(&format!("| {} |", other.name()));
        for k in KAPPAS {
            let d = paired(metrics, scenario, (base, "cb"), (other, "cb"), k);
            if d.is_empty() {
                out.push_str(" – |");
                continue;
            }
            let (m, lo, hi) = bootstrap_mean(&d);
            let wins = d.iter().filter(|x| **x < 0.0).count();
            out.push_str(&format!(" {m:.4} [{lo:.4}, {hi:.4}], {wins}/{} |", d.len()));
        }
        out.push('\n');
    }
}

/// The selection rules against eq. 19, per method that ran more than one
/// rule: each rule's mean regret per κ, and the paired per-seed difference
/// rule − eq. 19 (negative: the rule better) with the seeds it won.
fn rules_markdown(
    out: &mut String,
    summary: &[SummaryRecord],
    metrics: &[SelectionRecord],
    scenario: &str,
) {
    for method in Method::ALL {
        let mut rules: Vec<&str> = summary
            .iter()
            .filter(|s| s.scenario == scenario && s.method == method && s.rule != "cb")
            .map(|s| s.rule.as_str())
            .collect();
        rules.dedup();
        if rules.is_empty() {
            continue;
        }
        out.push_str(&format!(
            "\nSelection rules of {}: mean regret [95% bootstrap], then paired by seed, the rule's regret minus eq. 19's (negative: the rule better), and the seeds it was better / worse on.\n\n| rule |",
            method.name()
        ));
        for k in KAPPAS {
            out.push_str(&format!(" κ = {k} |"));
        }
        out.push_str("\n|---|");
        out.push_str(&"---|".repeat(KAPPAS.len()));
        out.push('\n');
        for rule in std::iter::once("cb").chain(rules.iter().copied()) {
            out.push_str(&format!("| {rule} |"));
            for k in KAPPAS {
                match summary.iter().find(|s| {
                    s.scenario == scenario && s.method == method && s.rule == rule && s.kappa == k
                }) {
                    Some(r) => out.push_str(&format!(
                        " {:.4} [{:.4}, {:.4}] |",
                        r.regret_mean, r.regret_lo, r.regret_hi
                    )),
                    None => out.push_str(" – |"),
                }
            }
            out.push('\n');
        }
        for rule in &rules {
            out.push_str(&format!("| {rule} − cb |"));
            for k in KAPPAS {
                let d = paired(metrics, scenario, (method, rule), (method, "cb"), k);
                if d.is_empty() {
                    out.push_str(" – |");
                    continue;
                }
                let (m, lo, hi) = bootstrap_mean(&d);
                let better = d.iter().filter(|x| **x < 0.0).count();
                let worse = d.iter().filter(|x| **x > 0.0).count();
                out.push_str(&format!(
                    " {m:+.4} [{lo:+.4}, {hi:+.4}], {better}/{worse} |"
                ));
            }
            out.push('\n');
        }
    }
}

#[cfg(test)]
mod tests;
