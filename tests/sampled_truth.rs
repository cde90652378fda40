//! The pendulum's sampled truth (what the study scores pendulum selections
//! against) and the `vbo grid` cells under it, recomputed here from the
//! objective itself: each cell's grid point by hand, its episodes run on
//! the documented trial streams `(TRUTH_SEED, c·R + r)`, and the sample
//! mean, unbiased variance, std, count and reach rate taken by hand; the
//! best cell per κ is the hand minimum of mean + κ·std; the truth at a
//! policy is the mean and std of `repeat` episodes on streams `r`.

use std::path::Path;

use vbo::optimizer::{stream, Stream};
use vbo::scenario::Scenario;
use vbo::study::truth::{Oracle, TruthSettings};
use vbo::study::KAPPAS;

/// The sampled truth's seed, as src/reference/files.md documents it.
const TRUTH_SEED: u64 = 0x7275_7468;

fn pendulum() -> Scenario {
    Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fig3-pendulum-vbo.toml"))
        .expect("loads")
}

/// (mean, unbiased variance, reach rate) of the episodes on `streams`.
fn episodes(
    scenario: &Scenario,
    theta: &[f64],
    streams: std::ops::Range<usize>,
) -> (f64, f64, f64) {
    let mut costs = Vec::new();
    let mut reached = 0usize;
    for index in streams {
        let mut rng = stream(TRUTH_SEED, index, Stream::Trial);
        let trial = scenario
            .objective()
            .evaluate(theta, &mut rng)
            .expect("the episode runs");
        costs.push(trial.cost);
        reached += usize::from(trial.extras[0] == "true");
    }
    let n = costs.len() as f64;
    let mean = costs.iter().sum::<f64>() / n;
    let var = costs.iter().map(|c| (c - mean) * (c - mean)).sum::<f64>() / (n - 1.0);
    (mean, var, reached as f64 / n)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn the_pendulums_sampled_truth_is_the_statistics_of_its_episodes() {
    let scenario = pendulum();
    assert_eq!(
        scenario.objective().extra_columns()[0],
        "reached",
        "the reach flag is the first extra column"
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let settings = TruthSettings {
        resolution: 3,
        grid_repeat: 4,
        repeat: 8,
    };
    let oracle = Oracle::new(&scenario, &KAPPAS, &settings, dir.path()).expect("truth");

    // The grid file, cell by cell.
    let text = std::fs::read_to_string(dir.path().join("fig3-pendulum-vbo-grid-3x4.csv"))
        .expect("the cached grid");
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("t1,t2,mean,var,std,n,reach_rate"),
        "header"
    );
    let mut cells = Vec::new();
    for (c, line) in lines.enumerate() {
        let f: Vec<f64> = line
            .split(',')
            .map(|v| v.parse().expect("a number"))
            .collect();
        // Both parameters on [0, 1.5], K = 3: 0, 0.75, 1.5, t2 fastest.
        let theta = [0.75 * (c / 3) as f64, 0.75 * (c % 3) as f64];
        assert_eq!(&f[..2], &theta, "cell {c}'s point");
        let (mean, var, reach) = episodes(&scenario, &theta, 4 * c..4 * c + 4);
        println!("cell {c} θ {theta:?}: mean {mean:.6} var {var:.3e} reach {reach}");
        assert!(close(f[2], mean), "cell {c}: mean {} vs {mean}", f[2]);
        assert!(close(f[3], var), "cell {c}: var {} vs {var}", f[3]);
        assert!(close(f[4], var.sqrt()), "cell {c}: std {}", f[4]);
        assert_eq!(f[5], 4.0, "cell {c}: n");
        assert_eq!(f[6], reach, "cell {c}: reach rate");
        cells.push((theta, mean, var.sqrt()));
    }
    assert_eq!(cells.len(), 9);
    // The cells must differ for the best-cell check to mean anything.
    assert!(cells.iter().any(|c| c.2 > 1e-6), "some cell is noisy");

    // The best cell per κ, one for each κ given.
    assert_eq!(oracle.best().len(), KAPPAS.len());
    for (best, kappa) in oracle.best().iter().zip(KAPPAS) {
        assert_eq!(best.kappa, kappa);
        let (theta, risk) = cells
            .iter()
            .map(|(t, m, s)| (t, m + kappa * s))
            .min_by(|a, b| a.1.partial_cmp(&b.1).expect("finite"))
            .expect("nine cells");
        println!("κ = {kappa}: best cell {theta:?}, risk {risk:.6}");
        assert_eq!(&best.theta[..], &theta[..], "κ = {kappa}");
        assert!(
            close(best.risk, risk),
            "κ = {kappa}: {} vs {risk}",
            best.risk
        );
    }

    // The truth at any policy: `repeat` fresh episodes on streams 0..repeat.
    for theta in [[0.63, 1.14], [1.03, 1.5], [0.2, 0.9]] {
        let t = oracle.truth(&theta).expect("truth");
        let (mean, var, _) = episodes(&scenario, &theta, 0..8);
        println!("truth at {theta:?}: {:.6} ± {:.6}", t.mean, t.std);
        assert!(close(t.mean, mean), "{theta:?}: mean {} vs {mean}", t.mean);
        assert!(
            close(t.std, var.sqrt()),
            "{theta:?}: std {} vs {}",
            t.std,
            var.sqrt()
        );
    }
}
