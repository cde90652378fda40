//! The study's statistics (`summarize` and the paired differences of the
//! Markdown report) against a recomputation written out here: group means,
//! medians and counts by hand, and the intervals by the documented
//! percentile bootstrap redone here (`bootstrap_mean` itself is also
//! checked against an independent bootstrap in src/study/report/tests.rs).

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vbo::study::report::{
    markdown, summarize, ConvergenceRecord, RunRecord, SelectionRecord, Tables,
};
use vbo::study::{Method, KAPPAS};

/// The resampling src/reference/files.md documents: 2000 means of `n`
/// draws with replacement from ChaCha8 seeded with 95, the 2.5% point the
/// 50th smallest of 2000 (index 50) and the 97.5% point index 1949.
fn same_bootstrap(v: &[f64]) -> (f64, f64) {
    let n = v.len();
    let mut rng = ChaCha8Rng::seed_from_u64(95);
    let mut means: Vec<f64> = (0..2000)
        .map(|_| {
            let mut s = 0.0;
            for _ in 0..n {
                s += v[rng.gen_range(0..n)];
            }
            s / n as f64
        })
        .collect();
    means.sort_by(f64::total_cmp);
    (means[50], means[1949])
}

/// Tables for two scenarios and the six methods over seeds 1..=7, with
/// `vbo-plus` missing seeds 4 and 6, `vbo-mixture` run on seeds 2, 3 and 6,
/// `vbo-plus-mixture` on 1, 2, 3 and 6,
/// `bo` missing seed 3 and `random` run
/// on seeds 1..=4 only (so pairing by seed matters), and three convergence trials per run and κ.
fn tables() -> Tables {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let mut t = Tables::default();
    for scenario in ["alpha", "beta"] {
        for method in Method::ALL {
            let seeds: Vec<u64> = match method {
                Method::Vbo => (1..=7).collect(),
                Method::VboPlus => vec![1, 2, 3, 5, 7],
                Method::VboMixture => vec![2, 3, 6],
                Method::VboPlusMixture => vec![1, 2, 3, 6],
                Method::Bo => vec![1, 2, 4, 5, 6, 7],
                Method::Random => (1..=4).collect(),
            };
            for &seed in &seeds {
                t.runs.push(RunRecord {
                    scenario: scenario.into(),
                    method,
                    seed,
                    trials: 10,
                    wall_seconds: rng.gen_range(0.5..2.0),
                });
                for kappa in KAPPAS {
                    let true_mean = rng.gen_range(0.0..1.0);
                    let true_std = rng.gen_range(0.0..0.5);
                    let true_risk = true_mean + kappa * true_std;
                    let best_risk = true_risk - rng.gen_range(0.0..0.3);
                    let pred_mean = true_mean + rng.gen_range(-0.2..0.2);
                    let pred_std = true_std + rng.gen_range(-0.1..0.1);
                    t.metrics.push(SelectionRecord {
                        scenario: scenario.into(),
                        method,
                        seed,
                        kappa,
                        rule: "cb".into(),
                        theta: "0.5".into(),
                        true_mean,
                        true_std,
                        true_risk,
                        best_risk,
                        regret: true_risk - best_risk,
                        pred_mean,
                        pred_std,
                        mean_error: pred_mean - true_mean,
                        std_error: pred_std - true_std,
                        pred_noise_std: pred_std,
                        pred_latent_std: 0.0,
                    });
                    let mut simple = rng.gen_range(0.5..1.0);
                    for trial in 1..=3 {
                        simple *= rng.gen_range(0.3..1.0);
                        t.convergence.push(ConvergenceRecord {
                            scenario: scenario.into(),
                            method,
                            seed,
                            kappa,
                            trial,
                            simple_regret: simple,
                        });
                    }
                }
            }
        }
    }
    t.sort();
    t
}

fn hand_median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    let n = s.len();
    if n % 2 == 1 {
        s[(n - 1) / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    }
}

fn hand_mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn summarize_recomputed_by_hand() {
    let t = tables();
    let summary = summarize(&t);
    assert_eq!(summary.len(), 2 * Method::ALL.len() * KAPPAS.len());
    let mut seen = BTreeMap::new();
    for s in &summary {
        let rows: Vec<&SelectionRecord> = t
            .metrics
            .iter()
            .filter(|m| m.scenario == s.scenario && m.method == s.method && m.kappa == s.kappa)
            .collect();
        let regrets: Vec<f64> = rows.iter().map(|r| r.regret).collect();
        let label = format!("{} {} κ {}", s.scenario, s.method.name(), s.kappa);
        assert_eq!(s.runs, rows.len(), "{label}");
        assert_eq!(s.regret_mean, hand_mean(&regrets), "{label}");
        assert_eq!(s.regret_median, hand_median(&regrets), "{label}");
        assert_eq!(
            (s.regret_lo, s.regret_hi),
            same_bootstrap(&regrets),
            "{label}"
        );
        let risks: Vec<f64> = rows.iter().map(|r| r.true_risk).collect();
        assert_eq!(s.true_risk_mean, hand_mean(&risks), "{label}");
        let abs_mean: Vec<f64> = rows
            .iter()
            .map(|r| (r.pred_mean - r.true_mean).abs())
            .collect();
        let abs_std: Vec<f64> = rows
            .iter()
            .map(|r| (r.pred_std - r.true_std).abs())
            .collect();
        assert!(
            (s.abs_mean_error - hand_mean(&abs_mean)).abs() <= 1e-15,
            "{label}"
        );
        assert!(
            (s.abs_std_error - hand_mean(&abs_std)).abs() <= 1e-15,
            "{label}"
        );
        // The last trial's simple regret (trial 3), averaged over the seeds.
        let finals: Vec<f64> = rows
            .iter()
            .map(|r| {
                t.convergence
                    .iter()
                    .filter(|c| {
                        c.scenario == r.scenario
                            && c.method == r.method
                            && c.seed == r.seed
                            && c.kappa == r.kappa
                    })
                    .max_by_key(|c| c.trial)
                    .expect("a convergence row")
                    .simple_regret
            })
            .collect();
        assert_eq!(s.final_simple_regret, hand_mean(&finals), "{label}");
        seen.insert(label, ());
    }
    assert_eq!(seen.len(), summary.len(), "one row per group");
    // The expected run counts per method.
    for s in &summary {
        let expected = match s.method {
            Method::Vbo => 7,
            Method::VboPlus => 5,
            Method::VboMixture => 3,
            Method::VboPlusMixture => 4,
            Method::Bo => 6,
            Method::Random => 4,
        };
        assert_eq!(s.runs, expected);
    }
}

/// `m [lo, hi], wins/n` cells of the report's `table`-th paired table
/// (1: vbo's, 2: vbo-plus's, 3: vbo-mixture's, 4: vbo-plus-mixture's) for
/// `other`.
fn paired_cells(report: &str, scenario: &str, table: usize, other: &str) -> Vec<String> {
    let section = report
        .split("## ")
        .find(|s| s.starts_with(scenario))
        .expect("the scenario's section");
    let table = section
        .split("Paired by seed")
        .nth(table)
        .expect("the paired table");
    let row = table
        .lines()
        .find(|l| l.starts_with(&format!("| {other} |")))
        .expect("the method's row");
    row.split('|')
        .map(str::trim)
        .filter(|c| !c.is_empty())
        .skip(1)
        .map(str::to_owned)
        .collect()
}

#[test]
fn paired_differences_match_a_hand_pairing_by_seed() {
    let t = tables();
    let report = markdown(&summarize(&t), &t);
    // (base, its table, the other method, the seeds both ran).
    let pairs = [
        (Method::Vbo, 1, Method::Bo, 6),
        (Method::Vbo, 1, Method::Random, 4),
        (Method::VboPlus, 2, Method::Vbo, 5),
        (Method::VboPlus, 2, Method::Bo, 4),
        (Method::VboPlus, 2, Method::Random, 3),
        (Method::VboPlusMixture, 4, Method::VboPlus, 3),
        (Method::VboPlusMixture, 4, Method::VboMixture, 3),
        (Method::VboPlusMixture, 4, Method::Vbo, 4),
        (Method::VboPlusMixture, 4, Method::Random, 3),
    ];
    for scenario in ["alpha", "beta"] {
        for (base, table, other, expected_n) in pairs {
            let name = other.name();
            let cells = paired_cells(&report, scenario, table, name);
            assert_eq!(cells.len(), KAPPAS.len(), "{scenario} {name}: {cells:?}");
            for (kappa, cell) in KAPPAS.iter().zip(&cells) {
                let regret = |method: Method, seed: u64| {
                    t.metrics
                        .iter()
                        .find(|m| {
                            m.scenario == scenario
                                && m.method == method
                                && m.seed == seed
                                && m.kappa == *kappa
                        })
                        .map(|m| m.regret)
                };
                let d: Vec<f64> = (1..=7)
                    .filter_map(|seed| Some(regret(base, seed)? - regret(other, seed)?))
                    .collect();
                assert_eq!(d.len(), expected_n);
                let wins = d.iter().filter(|x| **x < 0.0).count();
                let (lo, hi) = same_bootstrap(&d);
                let expected = format!(
                    "{:.4} [{lo:.4}, {hi:.4}], {wins}/{}",
                    hand_mean(&d),
                    d.len()
                );
                assert_eq!(
                    cell,
                    &expected,
                    "{scenario} {} − {name} κ {kappa}",
                    base.name()
                );
            }
        }
        // The first table's regret cells are the summary's.
        let section = report
            .split("## ")
            .find(|s| s.starts_with(scenario))
            .expect("section");
        let vbo_row = section
            .lines()
            .find(|l| l.starts_with("| vbo | 7 |"))
            .expect("vbo row with 7 runs");
        let regrets: Vec<f64> = t
            .metrics
            .iter()
            .filter(|m| m.scenario == scenario && m.method == Method::Vbo && m.kappa == KAPPAS[0])
            .map(|m| m.regret)
            .collect();
        assert!(
            vbo_row.contains(&format!("{:.4} [", hand_mean(&regrets))),
            "{vbo_row}"
        );
        let walls: Vec<f64> = t
            .runs
            .iter()
            .filter(|r| r.scenario == scenario && r.method == Method::Vbo)
            .map(|r| r.wall_seconds)
            .collect();
        assert!(
            vbo_row.ends_with(&format!(" {:.2} |", hand_mean(&walls))),
            "{vbo_row}"
        );
    }
}

/// Tables written before the selection rules existed (no `rule` column,
/// no noise and latent stds) still read: every row was eq. 19's CB, and
/// the two stds read as 0.
#[test]
fn tables_from_before_the_selection_rules_read_as_eq19() {
    use vbo::study::report::{read_csv, SummaryRecord};
    let dir = tempfile::tempdir().expect("tempdir");
    let metrics = dir.path().join("metrics.csv");
    std::fs::write(
        &metrics,
        "scenario,method,seed,kappa,theta,true_mean,true_std,true_risk,best_risk,regret,\
         pred_mean,pred_std,mean_error,std_error\n\
         fig1,vbo,3,1.5,0.25,0.5,0.1,0.65,0.6,0.05,0.52,0.12,0.02,0.02\n",
    )
    .expect("writes");
    let rows: Vec<SelectionRecord> = read_csv(&metrics).expect("an old metrics.csv reads");
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].rule, "cb");
    assert_eq!(
        (rows[0].seed, rows[0].kappa, rows[0].regret),
        (3, 1.5, 0.05)
    );
    assert_eq!(
        (rows[0].pred_noise_std, rows[0].pred_latent_std),
        (0.0, 0.0)
    );
    let summary = dir.path().join("summary.csv");
    std::fs::write(
        &summary,
        "scenario,method,kappa,runs,regret_mean,regret_lo,regret_hi,regret_median,\
         true_risk_mean,abs_mean_error,abs_std_error,final_simple_regret\n\
         fig1,bo,-1.5,20,0.1,0.05,0.2,0.08,0.4,0.01,0.02,0.09\n",
    )
    .expect("writes");
    let rows: Vec<SummaryRecord> = read_csv(&summary).expect("an old summary.csv reads");
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].rule, "cb");
    assert_eq!((rows[0].runs, rows[0].kappa), (20, -1.5));
}

/// Shards merge in any order into the canonical order that
/// src/reference/files.md documents (scenario, method in `Method::ALL`'s
/// order, seed, rule, κ in `KAPPAS`' order, trial), and the tables survive
/// a write and a read unchanged.
#[test]
fn shards_merge_in_any_order_into_the_canonical_order() {
    let whole = tables();
    let position = |m: Method| Method::ALL.iter().position(|x| *x == m).expect("a method");
    let rank = |k: f64| KAPPAS.iter().position(|x| *x == k).expect("a κ");
    let run_keys: Vec<_> = whole
        .runs
        .iter()
        .map(|r| (r.scenario.clone(), position(r.method), r.seed))
        .collect();
    assert!(run_keys.windows(2).all(|w| w[0] < w[1]), "runs in order");
    let metric_keys: Vec<_> = whole
        .metrics
        .iter()
        .map(|r| {
            (
                r.scenario.clone(),
                position(r.method),
                r.seed,
                r.rule.clone(),
                rank(r.kappa),
            )
        })
        .collect();
    assert!(
        metric_keys.windows(2).all(|w| w[0] < w[1]),
        "metrics in order"
    );
    let trial_keys: Vec<_> = whole
        .convergence
        .iter()
        .map(|r| {
            (
                r.scenario.clone(),
                position(r.method),
                r.seed,
                rank(r.kappa),
                r.trial,
            )
        })
        .collect();
    assert!(
        trial_keys.windows(2).all(|w| w[0] < w[1]),
        "convergence in order"
    );

    // Two shards by seed parity, each in reverse, merged the wrong way round.
    let shard = |odd: bool| {
        let keep = |seed: u64| (seed % 2 == 1) == odd;
        Tables {
            runs: whole
                .runs
                .iter()
                .rev()
                .filter(|r| keep(r.seed))
                .cloned()
                .collect(),
            metrics: whole
                .metrics
                .iter()
                .rev()
                .filter(|r| keep(r.seed))
                .cloned()
                .collect(),
            convergence: whole
                .convergence
                .iter()
                .rev()
                .filter(|r| keep(r.seed))
                .cloned()
                .collect(),
        }
    };
    let mut merged = shard(false);
    merged.extend(shard(true));
    assert_eq!(merged.runs.len(), whole.runs.len());
    assert_ne!(merged, whole);
    merged.sort();
    assert_eq!(merged, whole);

    let dir = tempfile::tempdir().expect("tempdir");
    whole.write(dir.path()).expect("writes");
    assert_eq!(Tables::read(dir.path()).expect("reads"), whole);
}

/// Every table of the Markdown report is well formed: a header, a
/// separator row of `---` cells, and rows, all with the same number of
/// cells (a table whose separator is short renders as plain text).
#[test]
fn every_markdown_table_is_well_formed() {
    let t = tables();
    let report = markdown(&summarize(&t), &t);
    let lines: Vec<&str> = report.lines().collect();
    let cells = |line: &str| line.matches('|').count() - 1;
    let mut tables_seen = 0;
    let mut i = 0;
    while i < lines.len() {
        if !lines[i].starts_with('|') {
            i += 1;
            continue;
        }
        let start = i;
        while i < lines.len() && lines[i].starts_with('|') {
            i += 1;
        }
        let table = &lines[start..i];
        tables_seen += 1;
        assert!(
            table.len() >= 3,
            "a header, a separator and a row: {table:?}"
        );
        let n = cells(table[0]);
        assert_eq!(
            table[1],
            format!("|{}", "---|".repeat(n)),
            "separator of {:?}",
            table[0]
        );
        for row in table {
            assert!(row.ends_with('|'), "{row}");
            assert_eq!(cells(row), n, "{row} (header {:?})", table[0]);
        }
    }
    assert!(tables_seen >= 8, "{tables_seen} tables");
}

/// Each scenario's section shows its own summary: the first table's cell
/// for a method and κ is that row's mean regret and interval, and the
/// error table has one row per summary row of that scenario and no other.
#[test]
fn each_section_shows_its_own_summary() {
    use vbo::study::report::SummaryRecord;
    let t = tables();
    let summary = summarize(&t);
    let report = markdown(&summary, &t);
    for scenario in ["alpha", "beta"] {
        let section = report
            .split("## ")
            .find(|s| s.starts_with(scenario))
            .expect("a section");
        let rows: Vec<&SummaryRecord> = summary.iter().filter(|s| s.scenario == scenario).collect();
        for method in Method::ALL {
            let line = section
                .lines()
                .find(|l| l.starts_with(&format!("| {} | ", method.name())))
                .expect("a row in the first table");
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            for (i, k) in KAPPAS.iter().enumerate() {
                let r = rows
                    .iter()
                    .find(|r| r.method == method && r.kappa == *k && r.rule == "cb")
                    .expect("a summary row");
                let want = format!(
                    "{:.4} [{:.4}, {:.4}]",
                    r.regret_mean, r.regret_lo, r.regret_hi
                );
                assert_eq!(cells[3 + i], want, "{scenario} {} κ = {k}", method.name());
            }
        }
        let errors = section
            .split("| method | rule | κ | mean abs error")
            .nth(1)
            .expect("an error table");
        let shown: Vec<(String, String)> = errors
            .lines()
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .map(|l| {
                let c: Vec<&str> = l.split('|').map(str::trim).collect();
                (c[1].to_owned(), c[4].to_owned())
            })
            .collect();
        let want: Vec<(String, String)> = rows
            .iter()
            .map(|r| {
                (
                    r.method.name().to_owned(),
                    format!("{:.4}", r.abs_mean_error),
                )
            })
            .collect();
        assert_eq!(shown, want, "{scenario}");
    }
}

/// A method that did not run on a scenario has no row there (nor a paired
/// table with nothing to pair: beta keeps vbo, vbo-plus and vbo-mixture, so VBO's
/// table against bo and random is left out), and a second
/// selection rule gets its table: its regret per κ, and the paired
/// differences from eq. 19's (here `risk:1` costs 0.01·(seed − 1) more:
/// mean 0.03 over seeds 1–7, worse on 6, tied on seed 1, which counts as
/// neither).
#[test]
fn the_report_follows_the_methods_and_rules_that_ran() {
    let mut t = tables();
    let baseline = |scenario: &str, method: Method| {
        scenario == "beta" && matches!(method, Method::Random | Method::Bo)
    };
    t.runs.retain(|r| !baseline(&r.scenario, r.method));
    t.metrics.retain(|r| !baseline(&r.scenario, r.method));
    t.convergence.retain(|r| !baseline(&r.scenario, r.method));
    let extra: Vec<SelectionRecord> = t
        .metrics
        .iter()
        .filter(|r| r.scenario == "alpha" && r.method == Method::Vbo)
        .map(|r| {
            let mut r = r.clone();
            r.rule = "risk:1".into();
            r.true_risk += 0.01 * (r.seed - 1) as f64;
            r.regret += 0.01 * (r.seed - 1) as f64;
            r
        })
        .collect();
    t.metrics.extend(extra);
    // On seeds 1 and 2 of alpha, bo selects what vbo does: a tie, which
    // is not a seed vbo was better on.
    let vbo_regret: Vec<(u64, f64, f64)> = t
        .metrics
        .iter()
        .filter(|r| r.scenario == "alpha" && r.method == Method::Vbo && r.rule == "cb")
        .map(|r| (r.seed, r.kappa, r.regret))
        .collect();
    for r in t.metrics.iter_mut() {
        if r.scenario == "alpha" && r.method == Method::Bo && r.seed <= 2 {
            let same = vbo_regret
                .iter()
                .find(|v| v.0 == r.seed && v.1 == r.kappa)
                .expect("vbo ran");
            r.regret = same.2;
        }
    }
    t.sort();
    let summary = summarize(&t);
    let report = markdown(&summary, &t);
    let section = |name: &str| {
        report
            .split("## ")
            .find(|s| s.starts_with(name))
            .expect("a section")
            .to_owned()
    };
    let (alpha, beta) = (section("alpha"), section("beta"));
    assert!(alpha.lines().any(|l| l.starts_with("| random |")));
    assert!(!beta.lines().any(|l| l.starts_with("| random |")), "{beta}");
    assert!(!beta.lines().any(|l| l.starts_with("| bo |")), "{beta}");
    assert!(!beta.contains("Paired by seed: VBO's"), "{beta}");
    assert!(!beta.contains("risk:1"));
    // VBO's paired table is against bo and random only, and its wins
    // count the seeds where the difference is below zero, not at it.
    let vbo_table = alpha
        .split("Paired by seed: VBO's regret minus")
        .nth(1)
        .expect("VBO's paired table");
    let vbo_rows: Vec<&str> = vbo_table
        .lines()
        .skip(4)
        .take_while(|l| l.starts_with('|'))
        .collect();
    assert_eq!(vbo_rows.len(), 2, "{vbo_rows:?}");
    assert!(vbo_rows[0].starts_with("| bo |") && vbo_rows[1].starts_with("| random |"));
    for (cell, k) in vbo_rows[0].split('|').map(str::trim).skip(2).zip(KAPPAS) {
        let regret = |m: Method, seed: u64| {
            t.metrics
                .iter()
                .find(|r| {
                    r.scenario == "alpha"
                        && r.method == m
                        && r.rule == "cb"
                        && r.seed == seed
                        && r.kappa == k
                })
                .map(|r| r.regret)
        };
        let diffs: Vec<f64> = (1..=7)
            .filter_map(|seed| Some(regret(Method::Vbo, seed)? - regret(Method::Bo, seed)?))
            .collect();
        assert_eq!(diffs.iter().filter(|d| **d == 0.0).count(), 2);
        let wins = diffs.iter().filter(|d| **d < 0.0).count();
        assert!(
            cell.ends_with(&format!(", {wins}/{}", diffs.len())),
            "κ = {k}: {cell}"
        );
    }
    let rule_row = alpha
        .lines()
        .find(|l| l.starts_with("| risk:1 − cb |"))
        .expect("the paired rule row");
    for cell in rule_row
        .split('|')
        .map(str::trim)
        .skip(2)
        .filter(|c| !c.is_empty())
    {
        assert!(cell.starts_with("+0.0300 ["), "{cell}");
        assert!(cell.ends_with(", 0/6"), "{cell}");
    }
    let plain = alpha
        .lines()
        .find(|l| l.starts_with("| risk:1 |"))
        .expect("the rule's own row");
    for (cell, k) in plain.split('|').map(str::trim).skip(2).zip(KAPPAS) {
        let r = summary
            .iter()
            .find(|s| {
                s.scenario == "alpha"
                    && s.method == Method::Vbo
                    && s.rule == "risk:1"
                    && s.kappa == k
            })
            .expect("a summary row");
        assert_eq!(
            cell,
            format!(
                "{:.4} [{:.4}, {:.4}]",
                r.regret_mean, r.regret_lo, r.regret_hi
            )
        );
    }
}
