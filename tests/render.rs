//! `vbo render ubot`: an SVG strip of one episode, with every body drawn in
//! every frame.

use std::process::Command;

#[test]
fn render_writes_an_svg_strip_of_the_episode() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = Command::new(env!("CARGO_BIN_EXE_vbo"))
        .args([
            "render",
            "ubot",
            "--at",
            "2.7,2.7,15",
            "--seed",
            "3",
            "--frames",
            "6",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .expect("vbo render");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let svg = std::fs::read_to_string(dir.path().join("ubot-strip.svg")).expect("written");
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert_eq!(svg.matches("t = ").count(), 6, "six labelled frames");
    // 11-DoF robot: base, torso, 8 arm links, 2 wheels, plus the ball.
    let shapes = svg.matches("<polygon").count() + svg.matches("<circle").count();
    assert!(shapes >= 6 * 12, "{shapes} shapes");
    assert!(svg.contains("(impact)"), "the impact frame is marked");
    let bad = Command::new(env!("CARGO_BIN_EXE_vbo"))
        .args(["render", "ubot", "--at", "2.7,2.7", "--out"])
        .arg(dir.path())
        .output()
        .expect("vbo render");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("3 values"));
}

#[test]
fn the_fixed_arm_baseline_falls() {
    let scenario =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fig6-ubot.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_vbo"))
        .arg("eval")
        .arg(&scenario)
        .args(["--fixed-arms", "--repeat", "3", "--seed", "2"])
        .output()
        .expect("vbo eval");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("trial,cost,failed,energy,impact_momentum")
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 3);
    assert!(
        rows.iter().all(|r| r.split(',').nth(2) == Some("true")),
        "{rows:?}"
    );
}
