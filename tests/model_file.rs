//! `model.json`: reproducible bit for bit, complete (every prediction can be
//! recomputed from its fields alone, here by independent dense code), and
//! reloaded to the same model.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde_json::Value;
use vbo::surrogate::fit::FitSettings;
use vbo::surrogate::model::{LinearConstraint, Model, OriginalPrediction, SurrogateKind};

const BOUNDS: [(f64, f64); 2] = [(0.0, 1.5), (-2.0, 3.0)];

fn trials(seed: u64) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x: Vec<Vec<f64>> = (0..18)
        .map(|_| {
            BOUNDS
                .iter()
                .map(|(lo, hi)| rng.gen_range(*lo..*hi))
                .collect()
        })
        .collect();
    let y = x
        .iter()
        .map(|t| {
            50.0 + 10.0 * (2.0 * t[0]).sin()
                + t[1]
                + (0.5 + 2.0 * t[0]) * rng.sample::<f64, _>(StandardNormal)
        })
        .collect();
    (x, y)
}

fn fit(kind: SurrogateKind, seed: u64) -> Model {
    let (x, y) = trials(1);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let constraint = LinearConstraint {
        a: vec![1.0, -1.0],
        b: 0.5,
    };
    Model::fit(
        kind,
        vec!["t1".into(), "t2".into()],
        &BOUNDS,
        vec![constraint],
        &x,
        &y,
        &FitSettings::default(),
        &mut rng,
    )
    .expect("fits")
}

#[test]
fn same_seed_gives_a_bit_identical_file() {
    for kind in [SurrogateKind::Vhgp, SurrogateKind::Gp] {
        let a = fit(kind, 42).to_json().expect("serializes");
        let b = fit(kind, 42).to_json().expect("serializes");
        assert_eq!(a, b, "{kind:?}: two fits with seed 42 differ");
    }
}

#[test]
fn file_has_every_field_of_the_design() {
    let v: Value =
        serde_json::from_str(&fit(SurrogateKind::Vhgp, 3).to_json().expect("serializes"))
            .expect("json");
    for key in [
        "surrogate",
        "parameters",
        "bounds",
        "constraints",
        "x",
        "y",
        "input_transform",
        "output_transform",
        "kf",
        "kg",
        "mu0",
        "noise_variance",
        "lambda",
        "jitter",
        "priors",
        "bound",
        "bound_with_priors",
        "version",
    ] {
        assert!(v.get(key).is_some(), "model.json lacks {key}");
    }
    assert_eq!(v["surrogate"], "vhgp");
    assert_eq!(v["input_transform"]["offset"][1], -2.0);
    assert_eq!(v["input_transform"]["scale"][1], 5.0);
    assert!(v["kf"]["lengthscales"]
        .as_array()
        .is_some_and(|l| l.len() == 2));
    assert!(v["lambda"].as_array().is_some_and(|l| l.len() == 18));
    assert!(v["noise_variance"].is_null());
    let g: Value = serde_json::from_str(&fit(SurrogateKind::Gp, 3).to_json().expect("serializes"))
        .expect("json");
    assert_eq!(g["surrogate"], "gp");
    assert!(g["noise_variance"].as_f64().is_some_and(|n| n > 0.0));
    assert!(g["kg"].is_null() && g["lambda"].is_null() && g["mu0"].is_null());
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|e| e.as_f64().expect("number"))
        .collect()
}

fn se(k: &Value, a: &[f64], b: &[f64]) -> f64 {
    let ls = f64s(&k["lengthscales"]);
    let r2: f64 = a
        .iter()
        .zip(b)
        .zip(&ls)
        .map(|((a, b), l)| ((a - b) / l).powi(2))
        .sum();
    k["variance"].as_f64().expect("variance") * (-0.5 * r2).exp()
}

/// Eq. 3-4 or 8-10 from the file's fields, with explicit inverses and the
/// Woodbury form Σ = K_g − K_g (K_g + Λ⁻¹)⁻¹ K_g.
fn predict_from_file(v: &Value, theta: &[f64]) -> OriginalPrediction {
    let offset = f64s(&v["input_transform"]["offset"]);
    let scale = f64s(&v["input_transform"]["scale"]);
    let (ym, ys) = (
        v["output_transform"]["mean"].as_f64().expect("mean"),
        v["output_transform"]["std"].as_f64().expect("std"),
    );
    let unit = |t: &[f64]| -> Vec<f64> {
        t.iter()
            .zip(offset.iter().zip(&scale))
            .map(|(t, (o, s))| (t - o) / s)
            .collect()
    };
    let z: Vec<Vec<f64>> = v["x"]
        .as_array()
        .expect("x")
        .iter()
        .map(|r| unit(&f64s(r)))
        .collect();
    let y = DVector::from_iterator(z.len(), f64s(&v["y"]).iter().map(|c| (c - ym) / ys));
    let zs = unit(theta);
    let n = z.len();
    let jitter = v["jitter"].as_f64().expect("jitter");
    let gram = |k: &Value| {
        DMatrix::from_fn(n, n, |i, j| {
            se(k, &z[i], &z[j]) + if i == j { jitter } else { 0.0 }
        })
    };
    let cross = |k: &Value| DVector::from_fn(n, |i, _| se(k, &z[i], &zs));
    let kf = gram(&v["kf"]);
    let kf_star = cross(&v["kf"]);
    let (noise, noise_log_mean, noise_log_var) = if v["surrogate"] == "gp" {
        let s2 = v["noise_variance"].as_f64().expect("noise");
        (DVector::from_element(n, s2), s2.ln(), 0.0)
    } else {
        let lambda = DVector::from_vec(f64s(&v["lambda"]));
        let mu0 = v["mu0"].as_f64().expect("mu0");
        let kg = gram(&v["kg"]);
        let kg_star = cross(&v["kg"]);
        let inner = (&kg + DMatrix::from_diagonal(&lambda.map(|l| 1.0 / l)))
            .try_inverse()
            .expect("K_g + Λ⁻¹ invertible");
        let sigma = &kg - &kg * &inner * &kg;
        let beta = lambda.add_scalar(-0.5);
        let mu = (&kg * &beta).add_scalar(mu0);
        let r = DVector::from_fn(n, |i, _| (mu[i] - sigma[(i, i)] / 2.0).exp());
        let mean = kg_star.dot(&beta) + mu0;
        let var =
            v["kg"]["variance"].as_f64().expect("variance") - kg_star.dot(&(&inner * &kg_star));
        (r, mean, var)
    };
    let a_inv = (kf + DMatrix::from_diagonal(&noise))
        .try_inverse()
        .expect("K_f + R invertible");
    let latent_mean = kf_star.dot(&(&a_inv * &y));
    let latent_var =
        v["kf"]["variance"].as_f64().expect("variance") - kf_star.dot(&(&a_inv * &kf_star));
    let var = ys * ys * (latent_var + (noise_log_mean + noise_log_var / 2.0).exp());
    OriginalPrediction {
        mean: ym + ys * latent_mean,
        var,
        std: var.sqrt(),
        latent_mean: ym + ys * latent_mean,
        latent_var: ys * ys * latent_var,
        noise_log_mean: noise_log_mean + 2.0 * ys.ln(),
        noise_log_var,
    }
}

fn fields(p: &OriginalPrediction) -> [f64; 7] {
    [
        p.mean,
        p.var,
        p.std,
        p.latent_mean,
        p.latent_var,
        p.noise_log_mean,
        p.noise_log_var,
    ]
}

#[test]
fn predictions_recomputed_from_the_file_alone_agree() {
    for kind in [SurrogateKind::Vhgp, SurrogateKind::Gp] {
        let model = fit(kind, 9);
        let v: Value = serde_json::from_str(&model.to_json().expect("serializes")).expect("json");
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut worst = 0.0_f64;
        for _ in 0..50 {
            let theta: Vec<f64> = BOUNDS
                .iter()
                .map(|(lo, hi)| rng.gen_range(*lo..*hi))
                .collect();
            let ours = fields(&model.predict(&theta));
            let theirs = fields(&predict_from_file(&v, &theta));
            for (a, b) in ours.iter().zip(&theirs) {
                worst = worst.max((a - b).abs() / b.abs().max(1e-3));
            }
        }
        println!("{kind:?}: worst relative difference to the file-only recomputation {worst:e}");
        assert!(worst <= 1e-6, "{kind:?}: predictions differ by {worst:e}");
    }
}

#[test]
fn saved_and_loaded_model_predicts_the_same() {
    let dir = tempfile::tempdir().expect("temp dir");
    for kind in [SurrogateKind::Vhgp, SurrogateKind::Gp] {
        let model = fit(kind, 5);
        let path = dir.path().join("model.json");
        model.save(&path).expect("saves");
        let loaded = Model::load(&path).expect("loads");
        assert_eq!(loaded.kind(), kind);
        assert_eq!(model.parameters(), ["t1", "t2"]);
        assert_eq!(model.bounds(), BOUNDS);
        assert_eq!(
            model.constraints(),
            [LinearConstraint {
                a: vec![1.0, -1.0],
                b: 0.5
            }]
        );
        assert_eq!(loaded.parameters(), model.parameters());
        assert_eq!(loaded.bounds(), model.bounds());
        assert_eq!(loaded.constraints(), model.constraints());
        for theta in [[0.1, -1.0], [0.75, 0.5], [1.4, 2.9]] {
            assert_eq!(
                fields(&loaded.predict(&theta)),
                fields(&model.predict(&theta)),
                "{kind:?} at {theta:?}"
            );
        }
        assert_eq!(
            loaded.to_json().expect("serializes"),
            model.to_json().expect("serializes")
        );
    }
}

/// `vbo fit --out` replaces the file whole (temporary file and rename): a
/// symlink planted at the path is replaced, never written through, and no
/// temporary file is left beside it.
#[test]
fn save_replaces_the_file_and_never_writes_through_a_symlink() {
    let dir = tempfile::tempdir().expect("temp dir");
    let victim = dir.path().join("precious.txt");
    std::fs::write(&victim, "the user's data\n").expect("writes");
    let path = dir.path().join("model.json");
    std::os::unix::fs::symlink(&victim, &path).expect("symlink");
    let model = fit(SurrogateKind::Gp, 2);
    model.save(&path).expect("saves");
    assert_eq!(
        std::fs::read_to_string(&victim).expect("reads"),
        "the user's data\n"
    );
    assert!(!std::fs::symlink_metadata(&path)
        .expect("exists")
        .file_type()
        .is_symlink());
    let loaded = Model::load(&path).expect("loads");
    assert_eq!(
        loaded.to_json().expect("serializes"),
        model.to_json().expect("serializes")
    );
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .expect("lists")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "left behind: {names:?}");
}

#[test]
fn transforms_round_trip_and_map_the_bounds_to_the_unit_box() {
    let model = fit(SurrogateKind::Gp, 1);
    assert_eq!(model.to_model_space(&[0.0, -2.0]), vec![0.0, 0.0]);
    assert_eq!(model.to_model_space(&[1.5, 3.0]), vec![1.0, 1.0]);
    let theta = [0.3, 1.7];
    let back = model.from_model_space(&model.to_model_space(&theta));
    assert!(back.iter().zip(&theta).all(|(a, b)| (a - b).abs() < 1e-12));
    // The constraint t1 − t2 ≤ 0.5 holds at θ exactly when its model-space
    // form holds at z.
    let c = &model.constraints_in_model_space()[0];
    for theta in [[1.0, 0.2], [1.0, 0.8]] {
        let z = model.to_model_space(&theta);
        let lhs: f64 = c.a.iter().zip(&z).map(|(a, z)| a * z).sum();
        assert_eq!(lhs <= c.b, theta[0] - theta[1] <= 0.5);
    }
    // The surrogate predicts in model space what the model reports in
    // original units.
    let z = model.to_model_space(&theta);
    let p = model.surrogate().predict(&z);
    let o = model.output_transform();
    assert!((model.predict(&theta).mean - (o.mean + o.std * p.mean())).abs() < 1e-9);
}

/// `vbo fit` without `--bounds` takes each column's range, and a column
/// with one value a unit interval around it; `--bounds` text is `lo:hi`
/// pairs, and a pair that is not two numbers is named in the error.
#[test]
fn bounds_come_from_the_data_or_from_lo_hi_text() {
    use vbo::surrogate::model::{bounds_from_data, parse_bounds, ModelError};
    let x = [
        vec![1.0, 5.0, -3.0],
        vec![3.0, 5.0, 2.0],
        vec![2.0, 5.0, -7.5],
    ];
    assert_eq!(bounds_from_data(&x), [(1.0, 3.0), (4.5, 5.5), (-7.5, 2.0)]);
    assert!(bounds_from_data(&[]).is_empty());
    assert_eq!(
        parse_bounds("0:1, -2.5 : 3e1").expect("two pairs"),
        [(0.0, 1.0), (-2.5, 30.0)]
    );
    for (text, pair) in [("0:1,2", "2"), ("a:1", "a:1"), ("0:b,1:2", "0:b")] {
        match parse_bounds(text) {
            Err(ModelError::BoundsSyntax(p)) => assert_eq!(p, pair, "{text}"),
            other => panic!("{text}: {other:?}"),
        }
    }
}

/// A `model.json` whose values cannot make a model (edited by hand, or
/// from another tool) is refused with the field named, never loaded to
/// predict nonsense: transforms of the wrong length or with a scale that
/// is not positive, kernels and priors that are not positive, a VHGP
/// without its noise GP, a GP without its noise, priors under which the
/// fitted bound is not finite.
#[test]
fn a_model_file_with_impossible_values_is_refused_by_field() {
    use vbo::surrogate::model::ModelError;
    use SurrogateKind::{Gp, Vhgp};
    let edits = [
        (Vhgp, "/input_transform/scale/0", "0", "input_transform"),
        (Vhgp, "/input_transform/scale/1", "-1", "input_transform"),
        (Vhgp, "/input_transform/offset", "[0.0]", "input_transform"),
        (Vhgp, "/input_transform/scale", "[1.0]", "input_transform"),
        (Vhgp, "/output_transform/std", "0", "output_transform"),
        (Gp, "/output_transform/std", "-2", "output_transform"),
        (Vhgp, "/kf/variance", "0", "kf needs"),
        (Gp, "/kf/lengthscales/1", "-0.3", "kf needs"),
        (Vhgp, "/kg/variance", "-1", "kg needs"),
        (Vhgp, "/kg", "null", "needs kg"),
        (Vhgp, "/mu0", "null", "needs mu0"),
        (Vhgp, "/lambda", "null", "needs lambda"),
        (Gp, "/noise_variance", "null", "needs noise_variance"),
        (Vhgp, "/priors/kf_variance/std", "0", "priors.kf_variance"),
        (
            Vhgp,
            "/priors/kf_lengthscale/std",
            "-1",
            "priors.kf_lengthscale",
        ),
        (Vhgp, "/priors/kg_variance/std", "0", "priors.kg_variance"),
        (
            Vhgp,
            "/priors/kg_lengthscale/std",
            "0",
            "priors.kg_lengthscale",
        ),
        (Gp, "/priors/noise_level/std", "0", "priors.noise_level"),
        (
            Vhgp,
            "/priors/kf_variance/mean",
            "1e300",
            "non-finite bound",
        ),
        (Gp, "/priors/noise_level/mean", "-1e300", "non-finite bound"),
    ];
    let file = |kind: SurrogateKind| -> Value {
        let text = fit(kind, 3).to_json().expect("serializes");
        Model::from_json(&text).expect("the unedited file loads");
        serde_json::from_str(&text).expect("json")
    };
    let (vhgp, gp) = (file(Vhgp), file(Gp));
    for (kind, path, value, named) in edits {
        let mut v = if kind == Vhgp {
            vhgp.clone()
        } else {
            gp.clone()
        };
        *v.pointer_mut(path).unwrap_or_else(|| panic!("{path}")) =
            serde_json::from_str(value).expect("a JSON value");
        match Model::from_json(&v.to_string()) {
            Err(ModelError::Inconsistent(message)) => {
                assert!(message.contains(named), "{kind:?} {path}: {message}");
            }
            other => panic!("{kind:?} {path} = {value}: {other:?}"),
        }
    }
}

/// The costs are standardized by their sample mean and their sample std
/// with `n − 1` (recomputed here in two passes), and a constant cost by
/// std 1, so that it still fits.
#[test]
fn the_output_transform_is_the_costs_sample_mean_and_std() {
    let (x, y) = trials(1);
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let std = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    for kind in [SurrogateKind::Vhgp, SurrogateKind::Gp] {
        let out = fit(kind, 2).output_transform();
        assert!((out.mean - mean).abs() <= 1e-12 * mean.abs(), "{kind:?}");
        assert!((out.std - std).abs() <= 1e-12 * std, "{kind:?}");
    }
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let constant = Model::fit(
        SurrogateKind::Gp,
        vec!["t1".into(), "t2".into()],
        &BOUNDS,
        Vec::new(),
        &x,
        &vec![4.25; x.len()],
        &FitSettings::default(),
        &mut rng,
    )
    .expect("a constant cost fits");
    assert_eq!(constant.output_transform().mean, 4.25);
    assert_eq!(constant.output_transform().std, 1.0);
}
