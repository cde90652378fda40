//! `vbo fit`'s summary and `vbo predict`'s `noise_std`, checked
//! independently: the closed-form leave-one-out of
//! `surrogate::diagnostics` against solving the N − 1 point system for
//! every i, `noise_std` against Monte Carlo over the log-normal noise
//! variance, and `vbo plot model` for 1, 2 and 3 parameters.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};
use vbo::surrogate::diagnostics::diagnose;
use vbo::surrogate::fit::FitSettings;
use vbo::surrogate::kernel::SquaredExponential;
use vbo::{Model, SurrogateKind};

/// Φ⁻¹(0.975): `loo_coverage` counts the errors within this many
/// predictive stds (a central 95% interval).
const Z95: f64 = 1.959_963_984_540_054;

/// Heteroscedastic 1-D data: quiet on the left, loud on the right.
fn data(n: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let x: Vec<Vec<f64>> = (0..n)
        .map(|i| vec![2.0 + 4.0 * i as f64 / (n - 1) as f64])
        .collect();
    let y = x
        .iter()
        .map(|t| {
            let e: f64 = StandardNormal.sample(&mut rng);
            10.0 * (t[0] - 4.0).powi(2) / 4.0 + (0.1 + 0.8 * (t[0] - 2.0) / 4.0) * e
        })
        .collect();
    (x, y)
}

fn fit(kind: SurrogateKind) -> Model {
    let (x, y) = data(25);
    let settings = FitSettings {
        restarts: 3,
        ..FitSettings::default()
    };
    Model::fit(
        kind,
        vec!["a".into()],
        &[(2.0, 6.0)],
        Vec::new(),
        &x,
        &y,
        &settings,
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .expect("fits")
}

/// Brute force: for each i, the latent posterior of the other N − 1 points
/// (kernel K_f, noise `noise` on the diagonal) at x_i, by a fresh solve.
fn brute_force_loo(model: &Model, kernel: &SquaredExponential, noise: &[f64]) -> Vec<(f64, f64)> {
    let out = model.output_transform();
    let z: Vec<Vec<f64>> = model.x().iter().map(|t| model.to_model_space(t)).collect();
    let y: Vec<f64> = model.y().iter().map(|v| (v - out.mean) / out.std).collect();
    let n = z.len();
    (0..n)
        .map(|i| {
            let keep: Vec<usize> = (0..n).filter(|&j| j != i).collect();
            let a = DMatrix::from_fn(n - 1, n - 1, |r, c| {
                let (p, q) = (keep[r], keep[c]);
                kernel.eval(&z[p], &z[q]) + if p == q { noise[p] } else { 0.0 }
            });
            let k = DVector::from_fn(n - 1, |r, _| kernel.eval(&z[keep[r]], &z[i]));
            let yv = DVector::from_fn(n - 1, |r, _| y[keep[r]]);
            let chol = a.cholesky().expect("SPD");
            let mean = k.dot(&chol.solve(&yv));
            let var = kernel.eval(&z[i], &z[i]) - k.dot(&chol.solve(&k));
            (mean, var)
        })
        .collect()
}

/// The two computations agree to about 1e-13 here; 1e-10 leaves room for
/// rounding and still sees the 1e-8 jitter on the noise diagonal (its sign
/// flipped moves the stds by 1e-7).
fn check_loo(model: &Model, kernel: &SquaredExponential, noise: &[f64]) {
    let out = model.output_transform();
    let d = diagnose(model);
    let brute = brute_force_loo(model, kernel, noise);
    let mut squared = 0.0;
    let mut inside = 0;
    for (i, ((m, v), point)) in brute.iter().zip(&d.loo).enumerate() {
        let p = model.predict(&model.x()[i]);
        let mean = out.mean + out.std * m;
        let std = (out.std * out.std * v.max(0.0) + p.noise_std().powi(2)).sqrt();
        assert!(
            (mean - point.mean).abs() < 1e-10 * (1.0 + mean.abs()),
            "point {i}: mean {mean} vs {}",
            point.mean
        );
        assert!(
            (std - point.std).abs() < 1e-10 * (1.0 + std),
            "point {i}: std {std} vs {}",
            point.std
        );
        let e = model.y()[i] - mean;
        squared += e * e;
        inside += usize::from(e.abs() <= Z95 * std);
    }
    let n = brute.len() as f64;
    assert!(((squared / n).sqrt() - d.loo_rmse).abs() < 1e-10 * (1.0 + d.loo_rmse));
    assert_eq!(inside as f64 / n, d.loo_coverage);
    assert!(d.loo_coverage > 0.5, "{d:?}");
}

#[test]
fn vhgp_loo_matches_a_brute_force_solve_per_point() {
    let model = fit(SurrogateKind::Vhgp);
    let v = model.vhgp().expect("a vhgp");
    let noise: Vec<f64> = v.noise_diagonal().iter().map(|r| r + v.jitter()).collect();
    check_loo(&model, v.kf(), &noise);
    let d = diagnose(&model);
    // Units: the length scale in parameter units is the model-space one
    // times the range 4; the signal std is in cost units.
    assert!((d.lengthscales[0] - 4.0 * v.kf().lengthscales()[0]).abs() < 1e-12);
    let std_y = model.output_transform().std;
    assert!((d.signal_std - std_y * v.kf().variance().sqrt()).abs() < 1e-9);
    // The data is loud on the right: the predicted noise spans a range,
    // that of `Model::predict`'s noise std (cost units) over the data.
    assert!(d.noise_std_range.0 < d.noise_std_range.1, "{d:?}");
    let (x, _) = data(25);
    let stds: Vec<f64> = x.iter().map(|t| model.predict(t).noise_std()).collect();
    let lo = stds.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = stds.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    assert!(
        (d.noise_std_range.0 - lo).abs() < 1e-9 * hi,
        "{lo} vs {d:?}"
    );
    assert!(
        (d.noise_std_range.1 - hi).abs() < 1e-9 * hi,
        "{hi} vs {d:?}"
    );
}

#[test]
fn gp_loo_matches_a_brute_force_solve_per_point() {
    let model = fit(SurrogateKind::Gp);
    let g = model.gp().expect("a gp");
    let noise = vec![g.noise_variance() + g.jitter(); model.y().len()];
    check_loo(&model, g.kernel(), &noise);
}

#[test]
fn noise_std_is_the_root_of_the_mean_lognormal_noise_variance() {
    let model = fit(SurrogateKind::Vhgp);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for theta in [2.5, 4.0, 5.5] {
        let p = model.predict(&[theta]);
        let log_r = Normal::new(p.noise_log_mean, p.noise_log_var.sqrt()).expect("normal");
        let draws = 400_000;
        let mean_r: f64 = (0..draws)
            .map(|_| log_r.sample(&mut rng).exp())
            .sum::<f64>()
            / draws as f64;
        let mc = mean_r.sqrt();
        assert!(
            (p.noise_std() - mc).abs() < 0.01 * mc,
            "θ = {theta}: noise_std {} vs Monte Carlo {mc}",
            p.noise_std()
        );
        // And it is the noise part of the predictive variance.
        assert!((p.var - p.latent_var - p.noise_std().powi(2)).abs() < 1e-9 * p.var);
    }
}

fn vbo(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_vbo"))
        .args(args)
        .output()
        .expect("vbo runs")
}

#[test]
fn fit_prints_its_summary_and_predict_its_noise_std() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (x, y) = data(20);
    let mut text = "a,cost\n".to_owned();
    for (t, c) in x.iter().zip(&y) {
        text.push_str(&format!("{},{c}\n", t[0]));
    }
    let csv = dir.path().join("d.csv");
    std::fs::write(&csv, text).expect("data");
    let model = dir.path().join("m.json");
    let p = |p: &std::path::Path| p.to_str().expect("utf-8").to_owned();
    let o = vbo(&[
        "fit",
        "--data",
        &p(&csv),
        "--params",
        "a",
        "--bounds",
        "2:6",
        "--restarts",
        "2",
        "--out",
        &p(&model),
    ]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    for needle in [
        "length scales (parameter units): a ",
        "signal std (cost units): ",
        "bound F ",
        "predicted noise std over the data: ",
        "leave-one-out: RMSE ",
        "inside the 95% interval",
    ] {
        assert!(err.contains(needle), "{needle:?} missing in {err}");
    }
    let at = dir.path().join("at.csv");
    std::fs::write(&at, "a\n3\n5\n").expect("points");
    let o = vbo(&["predict", "--model", &p(&model), "--at", &p(&at)]);
    let out = String::from_utf8(o.stdout).expect("utf-8");
    let header: Vec<&str> = out.lines().next().expect("header").split(',').collect();
    assert_eq!(header.last(), Some(&"noise_std"));
    let help = String::from_utf8(vbo(&["predict", "--help"]).stdout).expect("utf-8");
    for column in &header[1..] {
        assert!(help.contains(column), "--help does not document {column}");
    }
}

#[test]
fn plot_model_draws_one_two_and_three_parameters() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |p: &std::path::Path| p.to_str().expect("utf-8").to_owned();
    for d in 1..=3usize {
        let mut rng = ChaCha8Rng::seed_from_u64(d as u64);
        let names: Vec<String> = (0..d).map(|i| format!("p{i}")).collect();
        let mut text = names.join(",") + ",cost,failure\n";
        for i in 0..12 {
            let t: Vec<f64> = (0..d)
                .map(|_| rand::Rng::gen_range(&mut rng, 0.0..1.0))
                .collect();
            let cost: f64 = t.iter().map(|v| (v - 0.4) * (v - 0.4)).sum();
            let values: Vec<String> = t.iter().map(f64::to_string).collect();
            if i == 3 {
                text.push_str(&format!("{},,fell\n", values.join(",")));
            } else {
                text.push_str(&format!("{},{cost},\n", values.join(",")));
            }
        }
        let csv = dir.path().join(format!("d{d}.csv"));
        std::fs::write(&csv, text).expect("data");
        let model = dir.path().join(format!("m{d}.json"));
        let bounds = vec!["0:1"; d].join(",");
        let o = vbo(&[
            "fit",
            "--data",
            &p(&csv),
            "--params",
            &names.join(","),
            "--bounds",
            &bounds,
            "--restarts",
            "1",
            "--out",
            &p(&model),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let stem = dir.path().join(format!("plot{d}"));
        let o = vbo(&[
            "plot",
            "model",
            "--model",
            &p(&model),
            "--data",
            &p(&csv),
            "--out",
            &p(&stem),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for ext in ["png", "svg", "csv"] {
            assert!(stem.with_extension(ext).exists(), "{d}-D: no .{ext}");
        }
        let svg = std::fs::read_to_string(stem.with_extension("svg")).expect("svg");
        assert!(
            svg.contains("failed trials (1)"),
            "{d}-D: failures not marked"
        );
        let fitted = Model::load(&model).expect("model.json");
        plotted_model_layout(&fitted, &stem.with_extension("csv"));
    }
}

/// The CSV `vbo plot model` wrote beside its figure: its layout per number
/// of parameters, and its numbers, at a few of its points, the model's
/// prediction there.
fn plotted_model_layout(model: &Model, csv: &std::path::Path) {
    let text = std::fs::read_to_string(csv).expect("plot csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let number = |v: &str| v.parse::<f64>().expect("number");
    let names = model.parameters();
    let d = names.len();
    // Cell centres lo + (hi − lo)(i + ½)/n, ascending: a grid over the box.
    let centres = |values: &[f64], (lo, hi): (f64, f64)| {
        let n = values.len() as f64;
        for (i, v) in values.iter().enumerate() {
            let want = lo + (hi - lo) * (i as f64 + 0.5) / n;
            assert!(
                (v - want).abs() < 1e-12,
                "{d}-D: value {i} is {v}, not {want}"
            );
        }
    };
    // (policy, mean, std) of each row, then a few checked against predict.
    let mut plotted: Vec<(Vec<f64>, f64, f64)> = Vec::new();
    if d == 2 {
        assert_eq!(
            header,
            [names[0].as_str(), names[1].as_str(), "mean", "std"]
        );
        let mut xs: Vec<f64> = rows.iter().map(|r| number(r[0])).collect();
        xs.dedup();
        let ys: Vec<f64> = rows[..rows.len() / xs.len()]
            .iter()
            .map(|r| number(r[1]))
            .collect();
        let n = xs.len();
        assert!(n >= 20, "a {n} × {n} grid is too coarse");
        assert_eq!((ys.len(), rows.len()), (n, n * n), "an n × n grid");
        centres(&xs, model.bounds()[0]);
        centres(&ys, model.bounds()[1]);
        for (k, r) in rows.iter().enumerate() {
            let (x, y) = (number(r[0]), number(r[1]));
            assert_eq!((x, y), (xs[k / n], ys[k % n]), "row {k}: x-major order");
            plotted.push((vec![x, y], number(r[2]), number(r[3])));
        }
    } else {
        assert_eq!(header, ["parameter", "value", "mean", "std"]);
        // ≥ 3-D: through the trial with the lowest predicted mean; 1-D: the
        // slice is the whole line.
        let best = model
            .x()
            .iter()
            .min_by(|a, b| model.predict(a).mean.total_cmp(&model.predict(b).mean))
            .expect("trials")
            .clone();
        let per = rows.len() / d;
        assert!(per >= 20, "{per} points per slice are too few");
        assert_eq!(rows.len(), per * d, "one slice per parameter, all as long");
        for (j, name) in names.iter().enumerate() {
            let slice = &rows[j * per..(j + 1) * per];
            assert!(slice.iter().all(|r| r[0] == name), "slice {j} is {name}'s");
            let values: Vec<f64> = slice.iter().map(|r| number(r[1])).collect();
            centres(&values, model.bounds()[j]);
            for (r, v) in slice.iter().zip(values) {
                let mut theta = best.clone();
                theta[j] = v;
                plotted.push((theta, number(r[2]), number(r[3])));
            }
        }
    }
    assert!(
        plotted.iter().all(|p| p.1.is_finite() && p.2 > 0.0),
        "{d}-D: a band"
    );
    let k = plotted.len();
    for (theta, mean, std) in [0, k / 3, 2 * k / 3, k - 1].map(|i| &plotted[i]) {
        let p = model.predict(theta);
        assert_eq!((*mean, *std), (p.mean, p.std), "{d}-D at {theta:?}");
    }
}
