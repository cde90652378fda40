//! `vbo fit` and `vbo predict` as a user runs them: an evaluation CSV in,
//! model.json out, predictions as CSV with the columns of the contract
//! (`vbo::reference::files`, `vbo predict`), and bad data refused with a
//! message naming the line or column.

use std::path::Path;
use std::process::{Command, Output};

fn vbo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vbo"))
        .args(args)
        .output()
        .expect("runs vbo")
}

fn write(path: &Path, text: &str) {
    std::fs::write(path, text).expect("writes");
}

fn evaluations() -> String {
    let mut s = String::from("iteration,phase,a,b,cost,note\n");
    for i in 0..16 {
        let a = (i as f64 * 0.37) % 1.0;
        let b = (i as f64 * 0.61) % 1.0 * 2.0;
        let cost = (3.0 * a).sin() + b * b + 0.05 * ((i * 7 % 5) as f64 - 2.0);
        s.push_str(&format!("{i},random,{a},{b},{cost},x\n"));
    }
    s
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn fit_then_predict_writes_the_documented_columns() {
    let dir = tempfile::tempdir().expect("temp dir");
    let data = dir.path().join("evaluations.csv");
    let model = dir.path().join("model.json");
    let at = dir.path().join("at.csv");
    write(&data, &evaluations());
    write(&at, "b,a\n0.5,0.25\n1.5,0.75\n");
    for (surrogate, priors) in [("vhgp", "default"), ("gp", "none")] {
        let d = data.to_str().expect("utf-8 path");
        let m = model.to_str().expect("utf-8 path");
        let o = vbo(&[
            "fit",
            "--data",
            d,
            "--params",
            "a,b",
            "--surrogate",
            surrogate,
            "--seed",
            "3",
            "--out",
            m,
            "--priors",
            priors,
        ]);
        assert!(o.status.success(), "fit failed: {}", stderr(&o));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&model).expect("model written"))
                .expect("json");
        assert_eq!(json["surrogate"], surrogate);
        assert_eq!(json["parameters"], serde_json::json!(["a", "b"]));
        assert_eq!(json["priors"].is_null(), priors == "none");

        let o = vbo(&[
            "predict",
            "--model",
            m,
            "--at",
            at.to_str().expect("utf-8 path"),
        ]);
        assert!(o.status.success(), "predict failed: {}", stderr(&o));
        let text = String::from_utf8(o.stdout).expect("utf-8");
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("a,b,mean,var,std,latent_mean,latent_var,noise_log_mean,noise_log_var,noise_std")
        );
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
            .collect();
        assert_eq!(rows.len(), 2);
        assert_eq!(
            (rows[0][0], rows[0][1]),
            (0.25, 0.5),
            "parameters in the model's order"
        );
        // Every column is the library's `Model::predict` of the saved
        // model (printed with round-trip precision, so exactly), and the
        // columns obey eq. 10 by hand: var = c*² + exp(μ* + σ*²/2).
        let loaded = vbo::Model::load(&model).expect("model.json loads");
        for r in &rows {
            let p = loaded.predict(&[r[0], r[1]]);
            let expected = [
                p.mean,
                p.var,
                p.std,
                p.latent_mean,
                p.latent_var,
                p.noise_log_mean,
                p.noise_log_var,
                p.noise_std(),
            ];
            assert_eq!(&r[2..], &expected[..], "{surrogate}: row {r:?}");
            assert!(
                (r[4] - r[3].sqrt()).abs() <= 1e-12 * r[4].max(1.0),
                "std = √var"
            );
            let eq10 = r[6] + (r[7] + 0.5 * r[8]).exp();
            assert!(
                (r[3] - eq10).abs() <= 1e-12 * r[3],
                "{surrogate}: var {} vs {eq10}",
                r[3]
            );
            assert_eq!(r[2], r[5], "E[Ĵ*] = a*");
            if surrogate == "gp" {
                assert_eq!(r[8], 0.0, "the GP's σ*² is 0");
            }
        }
        // The predictions are of the data, not constants: the two points
        // differ.
        assert_ne!(rows[0][2], rows[1][2]);

        let out = dir.path().join("pred.csv");
        let o = vbo(&[
            "predict",
            "--model",
            m,
            "--at",
            at.to_str().expect("utf-8 path"),
            "--out",
            out.to_str().expect("utf-8 path"),
        ]);
        assert!(
            o.status.success() && o.stdout.is_empty(),
            "predict --out: {}",
            stderr(&o)
        );
        assert_eq!(
            std::fs::read_to_string(&out)
                .expect("written")
                .lines()
                .count(),
            3
        );
    }
}

fn refused(csv: &str, params: &str, expect: &[&str]) {
    let dir = tempfile::tempdir().expect("temp dir");
    let data = dir.path().join("data.csv");
    write(&data, csv);
    let out = dir.path().join("model.json");
    let o = vbo(&[
        "fit",
        "--data",
        data.to_str().expect("utf-8 path"),
        "--params",
        params,
        "--out",
        out.to_str().expect("utf-8 path"),
    ]);
    assert!(!o.status.success(), "accepted {csv:?}");
    let err = stderr(&o);
    for e in expect {
        assert!(err.contains(e), "message {err:?} lacks {e:?}");
    }
    assert!(!out.exists(), "wrote a model from bad data");
}

#[test]
fn bad_data_files_are_refused_naming_the_problem() {
    refused(
        "a,b,cost\n0.1,0.2,1.0\n0.3,0.4,nan\n0.5,0.6,2\n",
        "a,b",
        &["line 3", "\"cost\"", "not finite"],
    );
    refused(
        "a,b,cost\n0.1,0.2,1.0\n0.3,oops,1.5\n",
        "a,b",
        &["line 3", "\"b\"", "not a number"],
    );
    refused(
        "a,b,cost\n0.1,0.2,1.0\n0.3,0.4,1.5\n",
        "a,c",
        &["\"c\"", "a, b, cost"],
    );
    refused(
        "a,b,cost\n0.1,0.2,1.0\n0.3,0.4\n0.5,0.6,2\n",
        "a,b",
        &["line 3", "2 fields", "3"],
    );
    refused(
        "a,b,cost\n0.1,0.2,1.0\n",
        "a,b",
        &["1 data rows", "at least 2"],
    );
    refused("a,b\n0.1,0.2\n0.3,0.4\n", "a,b", &["\"cost\""]);
}

#[test]
fn unknown_surrogate_and_priors_are_refused() {
    let dir = tempfile::tempdir().expect("temp dir");
    let data = dir.path().join("data.csv");
    write(&data, &evaluations());
    let d = data.to_str().expect("utf-8 path");
    let o = vbo(&[
        "fit",
        "--data",
        d,
        "--params",
        "a,b",
        "--surrogate",
        "svm",
        "--out",
        "m.json",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("svm"),
        "{}",
        stderr(&o)
    );
    let o = vbo(&[
        "fit", "--data", d, "--params", "a,b", "--priors", "flat", "--out", "m.json",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("flat"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn malformed_bounds_are_refused_naming_the_pair() {
    let dir = tempfile::tempdir().expect("temp dir");
    let data = dir.path().join("data.csv");
    write(&data, &evaluations());
    let d = data.to_str().expect("utf-8 path");
    let model = dir.path().join("m.json");
    let m = model.to_str().expect("utf-8 path");
    for bounds in ["0:1,0-2", "0:1,a:2", "0:1"] {
        let o = vbo(&[
            "fit", "--data", d, "--params", "a,b", "--bounds", bounds, "--out", m,
        ]);
        let e = stderr(&o);
        assert!(!o.status.success(), "{bounds}: {e}");
        assert!(!e.contains("inconsistent model file"), "{bounds}: {e}");
        assert!(e.contains("bounds"), "{bounds}: {e}");
    }
    let o = vbo(&[
        "fit", "--data", d, "--params", "a,b", "--bounds", "0:1,0-2", "--out", m,
    ]);
    assert!(stderr(&o).contains("\"0-2\""), "{}", stderr(&o));
    assert!(!model.exists());
}

/// `--lambda-scale` reaches the fit (another path, so another model file)
/// and is refused, naming its range, outside 0.001 to 1000.
#[test]
fn the_lambda_scale_reaches_the_fit_and_is_bounded() {
    let dir = tempfile::tempdir().expect("temp dir");
    let data = dir.path().join("data.csv");
    write(&data, &evaluations());
    let d = data.to_str().expect("utf-8 path");
    let fitted = |scale: &str| {
        let out = dir.path().join(format!("m{scale}.json"));
        let m = out.to_str().expect("utf-8 path");
        let o = vbo(&[
            "fit",
            "--data",
            d,
            "--params",
            "a,b",
            "--restarts",
            "3",
            "--lambda-scale",
            scale,
            "--out",
            m,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read_to_string(&out).expect("model file")
    };
    assert_ne!(fitted("1"), fitted("0.1"));
    for bad in ["0", "-1", "2000", "x"] {
        let o = vbo(&[
            "fit",
            "--data",
            d,
            "--params",
            "a,b",
            &format!("--lambda-scale={bad}"),
            "--out",
            "m.json",
        ]);
        assert!(
            !o.status.success() && stderr(&o).contains("from 0.001 to 1000"),
            "{bad}: {}",
            stderr(&o)
        );
    }
}
