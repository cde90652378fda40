//! Issue 18 as processes: trials recorded by hand, grids and runs never lose
//! or garble a row under concurrency, never write outside their folder or
//! through a planted symlink, and refuse inputs that used to abort.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use vbo::experiment::journal::{read, Holder, Layout, RunLock};

fn vbo() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_vbo"));
    cmd.env("RUST_BACKTRACE", "0");
    cmd
}

fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name)
}

fn read_text(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// A hand-kept robot scenario: two parameters, trials run outside vbo.
fn robot(dir: &Path) -> PathBuf {
    let toml = dir.join("robot.toml");
    std::fs::write(
        &toml,
        "name = \"robot\"\n[objective]\nkind = \"external\"\n[[parameters]]\nname = \"a\"\nlow = 0.0\nhigh = 2.0\n[[parameters]]\nname = \"b\"\nlow = -1.0\nhigh = 1.0\n[surrogate]\nkind = \"vhgp\"\n[[phases]]\nkind = \"random\"\ncount = 2\n[[phases]]\nkind = \"ei\"\ncount = 5\nxi = 1.0\n",
    )
    .expect("write scenario");
    toml
}

fn observe(toml: &Path, data: &Path, at: &str, cost: &str) -> Command {
    let mut cmd = vbo();
    cmd.arg("observe")
        .arg("--scenario")
        .arg(toml)
        .arg("--data")
        .arg(data)
        .args(["--at", at, &format!("--cost={cost}")]);
    cmd
}

/// The iterations of a journal's rows, which must all parse.
fn iterations(path: &Path, parameters: &[&str]) -> Vec<usize> {
    let layout = Layout {
        parameters: parameters.iter().map(|p| p.to_string()).collect(),
        extras: Vec::new(),
    };
    let contents = read(path, &layout).unwrap_or_else(|e| panic!("{e}"));
    assert!(contents.torn.is_none(), "a torn line: {:?}", contents.torn);
    contents.rows.iter().map(|r| r.iteration).collect()
}

#[test]
fn twenty_concurrent_observes_record_twenty_distinct_rows() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = robot(dir.path());
    let data = dir.path().join("trials.csv");
    let children: Vec<_> = (0..20)
        .map(|i| {
            observe(&toml, &data, &format!("{},0.5", 0.05 * i as f64), "1.5")
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .expect("spawn observe")
        })
        .collect();
    for child in children {
        let out = child.wait_with_output().expect("observe ends");
        assert!(out.status.success(), "{}", stderr(&out));
    }
    assert_eq!(iterations(&data, &["a", "b"]), (1..=20).collect::<Vec<_>>());
}

#[test]
fn observe_racing_a_run_is_refused_and_never_loses_a_row() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let toml = long_fig1(dir.path());
    let mut run = vbo()
        .arg("run")
        .arg(&toml)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn run");
    let journal = out.join("evaluations.csv");
    while std::fs::read_to_string(&journal).map_or(0, |t| t.lines().count()) < 3 {
        assert!(
            run.try_wait().expect("wait").is_none(),
            "the run ended early"
        );
        std::thread::yield_now();
    }
    let (mut refused, mut recorded) = (0, 0);
    loop {
        let finished = run.try_wait().expect("wait").is_some();
        let o = observe(&toml, &journal, "0.5", "1.0")
            .output()
            .expect("observe");
        if o.status.success() {
            recorded += 1;
        } else {
            assert!(stderr(&o).contains("in use by vbo run"), "{}", stderr(&o));
            refused += 1;
        }
        if finished {
            break;
        }
    }
    assert!(run.wait().expect("run").success());
    assert!(refused >= 1, "no observe met the running run");

    // Through a symlink in another folder, the run's lock is still met.
    let lock = RunLock::acquire(&out, Holder::Run).expect("lock");
    let elsewhere = dir.path().join("elsewhere");
    std::fs::create_dir(&elsewhere).expect("mkdir");
    let link = elsewhere.join("link.csv");
    std::os::unix::fs::symlink(&journal, &link).expect("symlink");
    let o = observe(&toml, &link, "0.5", "1.0")
        .output()
        .expect("observe");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("in use by vbo run"), "{}", stderr(&o));
    drop(lock);
    assert!(recorded >= 1, "the observe after the run was refused");
    assert_eq!(
        iterations(&journal, &["x"]),
        (1..=70 + recorded).collect::<Vec<_>>()
    );
}

#[test]
fn observe_completes_a_last_row_without_its_newline_and_refuses_a_broken_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = robot(dir.path());
    let data = dir.path().join("trials.csv");
    assert!(observe(&toml, &data, "0.5,0.1", "1.25")
        .output()
        .expect("observe")
        .status
        .success());
    let mut text = read_text(&data);
    text.push_str("2,manual,1.0,0.3,2.5,");
    std::fs::write(&data, &text).expect("append by hand");
    let suggest = vbo()
        .arg("suggest")
        .arg("--scenario")
        .arg(&toml)
        .arg("--data")
        .arg(&data)
        .output()
        .expect("suggest");
    assert!(suggest.status.success(), "{}", stderr(&suggest));
    assert!(
        String::from_utf8_lossy(&suggest.stdout).contains("\n3,ei,"),
        "suggest counts the unterminated row: {}",
        String::from_utf8_lossy(&suggest.stdout)
    );
    let o = observe(&toml, &data, "1.5,-0.5", "0.75")
        .output()
        .expect("observe");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(iterations(&data, &["a", "b"]), [1, 2, 3]);
    assert!(read_text(&data).contains("2,manual,1.0,0.3,2.5,\n3,manual,"));

    let mut broken = read_text(&data);
    broken.push_str("4,manual,1.0");
    std::fs::write(&data, &broken).expect("a torn row");
    let o = observe(&toml, &data, "1.0,0.0", "2.0")
        .output()
        .expect("observe");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("trials.csv:5:"), "{}", stderr(&o));
    assert_eq!(read_text(&data), broken, "nothing changed");
}

/// A refusal that comes after another holder has locked the folder but
/// before it has written its name waits for the name (two `vbo grid`s
/// started together hit this window).
#[test]
fn a_refusal_right_after_the_holder_locked_still_names_it() {
    use std::io::Write;
    let dir = tempfile::tempdir().expect("tempdir");
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(dir.path().join(".vbo.lock"))
        .expect("opens the lock file");
    file.try_lock().expect("locks");
    let writer = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(30));
        file.write_all(b"vbo grid (pid 1)\n")
            .expect("writes its name");
        file
    });
    let err = RunLock::acquire(dir.path(), Holder::Run).expect_err("held");
    assert!(err.to_string().contains("in use by vbo grid"), "{err}");
    drop(writer.join().expect("the holder"));
}

#[test]
fn grid_takes_the_folder_lock() {
    let dir = tempfile::tempdir().expect("tempdir");
    let lock = RunLock::acquire(dir.path(), Holder::Run).expect("lock");
    let out = dir.path().join("grid.csv");
    let grid = || {
        vbo()
            .arg("grid")
            .arg(scenario("fig1-synthetic-vbo.toml"))
            .args(["--resolution", "12", "--repeat", "3", "--out"])
            .arg(&out)
            .output()
            .expect("grid")
    };
    let o = grid();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("in use by vbo run"), "{}", stderr(&o));
    assert!(!out.exists());
    drop(lock);

    // Two grids at once: each either refused or complete, never interleaved.
    let spawn = || {
        vbo()
            .arg("grid")
            .arg(scenario("fig1-synthetic-vbo.toml"))
            .args(["--resolution", "40", "--repeat", "4", "--out"])
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn grid")
    };
    let (a, b) = (spawn(), spawn());
    let results = [
        a.wait_with_output().expect("a"),
        b.wait_with_output().expect("b"),
    ];
    for r in &results {
        assert!(
            r.status.success() || stderr(r).contains("in use by vbo grid"),
            "{}",
            stderr(r)
        );
    }
    assert!(results.iter().any(|r| r.status.success()));
    let text = read_text(&out);
    assert_eq!(text.lines().count(), 41, "{text}");
    for (i, line) in text.lines().skip(1).enumerate() {
        assert_eq!(line.split(',').count(), 5, "line {}: {line}", i + 2);
    }
}

#[test]
fn run_refuses_outputs_it_did_not_write_unless_forced() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("mine");
    std::fs::create_dir(&out).expect("mkdir");
    std::fs::write(out.join("model.json"), "my own notes").expect("write");
    let run = |force: bool| {
        let mut cmd = vbo();
        cmd.arg("run")
            .arg(scenario("fig1-synthetic-vbo.toml"))
            .arg("--out")
            .arg(&out);
        if force {
            cmd.arg("--force");
        }
        cmd.output().expect("run")
    };
    let o = run(false);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(read_text(&out.join("model.json")), "my own notes");
    assert!(!out.join("evaluations.csv").exists());
    assert!(run(true).status.success());
    assert!(read_text(&out.join("model.json")).starts_with('{'));
}

#[test]
fn resume_with_another_seed_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let run = |seed: &str| {
        vbo()
            .arg("run")
            .arg(scenario("fig1-synthetic-vbo.toml"))
            .args(["--seed", seed, "--resume", "--out"])
            .arg(dir.path())
            .output()
            .expect("run")
    };
    assert!(run("3").status.success());
    let before = read_text(&dir.path().join("evaluations.csv"));
    let o = run("4");
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("started with --seed 3, not 4"),
        "{}",
        stderr(&o)
    );
    assert_eq!(read_text(&dir.path().join("evaluations.csv")), before);
    assert!(run("3").status.success());
}

#[test]
fn a_scenario_name_is_one_path_component() {
    let text = read_text(&scenario("fig1-synthetic-vbo.toml"));
    let first = text
        .lines()
        .find(|l| l.starts_with("name = "))
        .expect("a name line");
    for bad in [
        "../../escape",
        "/tmp/abs",
        "a\\\\b",
        "..",
        ".",
        "",
        "tab\\there",
    ] {
        let changed = text.replacen(first, &format!("name = \"{bad}\""), 1);
        let err = vbo::scenario::Scenario::parse(&changed, "s.toml")
            .expect_err(bad)
            .to_string();
        assert!(
            err.starts_with("s.toml:") && err.contains(": `name`: "),
            "{bad}: {err}"
        );
    }
    // And `vbo run` with such a name writes nothing outside.
    let dir = tempfile::tempdir().expect("tempdir");
    let work = dir.path().join("a/b");
    std::fs::create_dir_all(&work).expect("mkdir");
    let toml = work.join("s.toml");
    std::fs::write(&toml, text.replacen(first, "name = \"../../escape\"", 1)).expect("write");
    let o = vbo()
        .current_dir(&work)
        .arg("run")
        .arg(&toml)
        .output()
        .expect("run");
    assert!(!o.status.success());
    assert!(!dir.path().join("escape-seed1").exists());
}

#[test]
fn temp_files_never_follow_a_planted_symlink() {
    let dir = tempfile::tempdir().expect("tempdir");
    let victim = dir.path().join("victim");
    std::fs::write(&victim, "precious").expect("victim");
    let out = dir.path().join("run");
    std::fs::create_dir(&out).expect("mkdir");
    for name in ["model.tmp", "selections.tmp"] {
        std::os::unix::fs::symlink("../victim", out.join(name)).expect("symlink");
    }
    let o = vbo()
        .arg("run")
        .arg(scenario("fig1-synthetic-vbo.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(read_text(&victim), "precious");

    // The library's own temp names, planted too, are skipped.
    let target = dir.path().join("table.csv");
    let pid = std::process::id();
    for planted in [
        "table.tmp".to_owned(),
        format!(".table.csv.{pid}-0.tmp"),
        format!(".table.csv.{pid}-1.tmp"),
    ] {
        std::os::unix::fs::symlink("victim", dir.path().join(planted)).expect("symlink");
    }
    vbo::experiment::write_atomically(&target, b"a,b\n").expect("written");
    assert_eq!(read_text(&target), "a,b\n");
    assert_eq!(read_text(&victim), "precious");
}

/// A pendulum scenario with `setting = value` in its `[objective]`.
fn pendulum_with(dir: &Path, settings: &str) -> PathBuf {
    let text = read_text(&scenario("fig3-pendulum-vbo.toml"));
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    for setting in settings.lines() {
        let key = setting.split('=').next().expect("key").trim();
        match lines
            .iter()
            .position(|l| l.split('=').next().is_some_and(|k| k.trim() == key))
        {
            Some(at) => lines[at] = setting.to_owned(),
            None => {
                let kind = lines
                    .iter()
                    .position(|l| l == "kind = \"pendulum\"")
                    .expect("a pendulum objective");
                lines.insert(kind + 1, setting.to_owned());
            }
        }
    }
    let toml = dir.join("pendulum.toml");
    std::fs::write(&toml, lines.join("\n") + "\n").expect("write");
    toml
}

/// The 1-based line of the first `key = …` in `toml`.
fn key_line(toml: &Path, key: &str) -> usize {
    read_text(toml)
        .lines()
        .position(|l| l.split('=').next().is_some_and(|k| k.trim() == key))
        .expect("the key is written")
        + 1
}

/// uBot settings out of their physical range are refused by `vbo eval`
/// with the key's own line (in `[objective]` and in a motor's own table)
/// and a short number, before any episode runs.
#[test]
fn ubot_settings_out_of_range_are_refused_at_the_keys_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let base = read_text(&scenario("fig6-ubot.toml"));
    let motor = "\n[objective.shoulder_motor]\nsupply_voltage = 1e300\n\
                 torque_constant = 0.0302\nresistance = 0.6\ngear_ratio = 400.0\nefficiency = 0.6\n";
    for (setting, key, leaf, table) in [
        ("gravity = 1e300", "gravity", "gravity", ""),
        ("horizon = 1e-300", "horizon", "horizon", ""),
        (
            "failure_cost = 5.0",
            "shoulder_motor.supply_voltage",
            "supply_voltage",
            motor,
        ),
    ] {
        let text = base.replacen(
            "kind = \"ubot\"\n",
            &format!("kind = \"ubot\"\n{setting}\n{table}"),
            1,
        );
        let toml = dir.path().join("ubot.toml");
        std::fs::write(&toml, text).expect("write");
        let o = vbo()
            .arg("eval")
            .arg(&toml)
            .args(["--at", "8,9,4"])
            .output()
            .expect("eval");
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{setting}: {err}");
        assert!(err.contains(key), "{setting}: {err}");
        assert!(
            err.contains(&format!("ubot.toml:{}:", key_line(&toml, leaf))),
            "{setting}: the key's own line: {err}"
        );
        assert!(!err.contains("000000000000"), "a 300-digit number: {err}");
    }
}

fn eval(toml: &Path) -> Output {
    vbo()
        .arg("eval")
        .arg(toml)
        .args(["--at", "0.3,0.6", "--repeat", "3"])
        .output()
        .expect("eval")
}

#[test]
fn pendulum_settings_that_aborted_ode_are_refused_with_key_and_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    for setting in [
        "torque_std = 1e200",
        "mass = 1e-300",
        "gravity = 1e300",
        "length = 1e-300",
    ] {
        let o = eval(&pendulum_with(dir.path(), setting));
        assert_eq!(o.status.code(), Some(1), "{setting}: {}", stderr(&o));
        let err = stderr(&o);
        let name = setting.split(' ').next().expect("name");
        assert!(
            err.contains("`objective`") && err.contains(&format!("`{name}`")),
            "{setting}: {err}"
        );
        assert!(
            err.contains(&format!(
                "pendulum.toml:{}:",
                key_line(&dir.path().join("pendulum.toml"), name)
            )),
            "the key's own line: {err}"
        );
        assert!(!err.contains("000000000000"), "a 300-digit number: {err}");
    }
    // The corners of the accepted ranges run (or fail as a trial), never
    // abort.
    for corner in [
        "torque_mean = 1000.0\ntorque_std = 1000.0\nmass = 0.001\nlength = 0.01\ngravity = 100.0",
        "torque_mean = -1000.0\ntorque_std = 0.0\nmass = 1000.0\nlength = 100.0\ngravity = 0.0",
        "torque_mean = 1000.0\ntorque_std = 1000.0\nmass = 0.001\nlength = 0.01\ngravity = 100.0\ndt = 0.05",
    ] {
        let o = eval(&pendulum_with(dir.path(), corner));
        assert!(
            matches!(o.status.code(), Some(0 | 1)),
            "{corner}: {:?} {}",
            o.status,
            stderr(&o)
        );
        assert!(!stderr(&o).contains("ODE INTERNAL ERROR"), "{corner}");
    }
}

#[test]
fn sizes_that_aborted_allocating_are_refused_up_front_or_streamed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let fig3 = vbo()
        .args(["plot", "fig3", "--resolution", "100000", "--run"])
        .arg(dir.path())
        .arg("--out")
        .arg(dir.path().join("f"))
        .output()
        .expect("plot");
    assert_eq!(fig3.status.code(), Some(1), "{}", stderr(&fig3));
    assert!(stderr(&fig3).contains("--resolution must be 2 to 1000"));

    let study = vbo()
        .arg("study")
        .arg(scenario("fig1-synthetic-vbo.toml"))
        .args(["--seeds", "1..1000000000000", "--out"])
        .arg(dir.path().join("study"))
        .output()
        .expect("study");
    assert_eq!(study.status.code(), Some(1), "{}", stderr(&study));
    assert!(stderr(&study).contains("more than 100000 seeds"));

    let out = dir.path().join("grid.csv");
    let repeat = vbo()
        .arg("grid")
        .arg(scenario("hartmann3-vbo.toml"))
        .args(["--repeat", "2000000", "--out"])
        .arg(&out)
        .output()
        .expect("grid");
    assert_eq!(repeat.status.code(), Some(1), "{}", stderr(&repeat));
    assert!(stderr(&repeat).contains("--repeat 2 to 1000000"));

    // 3000³ cells: streamed, so rows appear at once instead of an abort.
    let mut grid = vbo()
        .arg("grid")
        .arg(scenario("hartmann3-vbo.toml"))
        .args(["--resolution", "3000", "--repeat", "2", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn grid");
    while std::fs::read_to_string(&out).map_or(0, |t| t.lines().count()) < 3 {
        if let Some(status) = grid.try_wait().expect("wait") {
            panic!("the grid ended ({status}) before writing its first cells");
        }
        std::thread::yield_now();
    }
    grid.kill().expect("kill");
    grid.wait().expect("reaped");
}

#[test]
fn a_closed_stdout_ends_quietly_and_the_files_are_written() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut child = vbo()
        .arg("run")
        .arg(scenario("fig1-synthetic-vbo.toml"))
        .arg("--out")
        .arg(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn run");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("run");
    assert!(out.status.success(), "{:?}: {}", out.status, stderr(&out));
    assert!(!stderr(&out).contains("panicked"));
    assert!(dir.path().join("selections.csv").exists());

    // `vbo study` reports on stderr only, so its closed stdout is never
    // written; the other commands that print a table are.
    for args in [
        vec!["select", "--kappa", "2,0,-2", "--model"],
        vec!["suggest", "--scenario"],
    ] {
        let mut command = vbo();
        command.args(&args);
        if args[0] == "select" {
            command.arg(dir.path().join("model.json"));
        } else {
            command
                .arg(scenario("fig1-synthetic-vbo.toml"))
                .arg("--data")
                .arg(dir.path().join("evaluations.csv"));
        }
        let mut child = command
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn");
        drop(child.stdout.take());
        let out = child.wait_with_output().expect(args[0]);
        assert!(
            out.status.success(),
            "{}: {:?}: {}",
            args[0],
            out.status,
            stderr(&out)
        );
        assert!(!stderr(&out).contains("panicked"), "{}", args[0]);
    }
}

/// `x,cost` rows of a smooth noisy-looking 1-D function.
fn fit_data(dir: &Path, rows: usize) -> PathBuf {
    let mut text = String::from("x,cost\n");
    for i in 0..rows {
        let x = i as f64 / rows as f64;
        text.push_str(&format!(
            "{x},{}\n",
            (6.0 * x).sin() + 0.1 * ((i * 7919) % 13) as f64
        ));
    }
    let path = dir.join("data.csv");
    std::fs::write(&path, text).expect("write");
    path
}

#[test]
fn fit_refuses_large_data_without_max_points_and_says_what_it_fits() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = fit_data(dir.path(), 501);
    let fit = |extra: &[&str]| {
        vbo()
            .arg("fit")
            .arg("--data")
            .arg(&data)
            .args(["--params", "x", "--restarts", "2", "--out"])
            .arg(dir.path().join("model.json"))
            .args(extra)
            .output()
            .expect("fit")
    };
    let refused = fit(&[]);
    assert_eq!(refused.status.code(), Some(1));
    assert!(
        stderr(&refused).contains("501 data rows") && stderr(&refused).contains("--max-points"),
        "{}",
        stderr(&refused)
    );
    let windowed = fit(&["--max-points", "30"]);
    assert!(windowed.status.success(), "{}", stderr(&windowed));
    assert!(
        stderr(&windowed).contains("fitting a vhgp to 30 trials"),
        "{}",
        stderr(&windowed)
    );
    let model = read_text(&dir.path().join("model.json"));
    assert!(model.contains("\"x\""), "{model}");

    let huge = dir.path().join("huge.csv");
    std::fs::write(&huge, "x,cost\n0.1,1.0\n0.2,1e308\n0.3,2.0\n").expect("write");
    let o = vbo()
        .arg("fit")
        .arg("--data")
        .arg(&huge)
        .args(["--params", "x", "--out"])
        .arg(dir.path().join("m.json"))
        .output()
        .expect("fit");
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("huge.csv, line 3: cost 1e308 is too large"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn huge_kappas_and_costs_are_refused_where_they_enter() {
    let text = read_text(&scenario("fig1-synthetic-vbo.toml"));
    let huge = text.replace("kappas = [1.5, -1.5]", "kappas = [1.5, 1e308]");
    let err = vbo::scenario::Scenario::parse(&huge, "s.toml")
        .expect_err("1e308")
        .to_string();
    assert!(
        err.contains(":34: `report.kappas`") && err.contains("1e308"),
        "{err}"
    );
    let cb = format!("{text}\n[[phases]]\nkind = \"cb\"\ncount = 2\nkappa = -1e3\n");
    let err = vbo::scenario::Scenario::parse(&cb, "s.toml")
        .expect_err("-1e3")
        .to_string();
    assert!(
        err.contains("`phases[2].kappa`") && err.contains("-1000.0"),
        "{err}"
    );

    let dir = tempfile::tempdir().expect("tempdir");
    let run = vbo()
        .arg("run")
        .arg(scenario("fig1-synthetic-vbo.toml"))
        .arg("--out")
        .arg(dir.path())
        .output()
        .expect("run");
    assert!(run.status.success());
    let select = vbo()
        .arg("select")
        .arg("--model")
        .arg(dir.path().join("model.json"))
        .args(["--kappa", "1e10"])
        .output()
        .expect("select");
    assert_eq!(select.status.code(), Some(1));
    assert!(
        stderr(&select).contains("κ = 10000000000.0 is outside [-100.0, 100.0]"),
        "{}",
        stderr(&select)
    );

    let toml = robot(dir.path());
    let data = dir.path().join("trials.csv");
    for (at, cost) in [("0.5,0.1", "1.25"), ("1.5,-0.5", "0.75")] {
        assert!(observe(&toml, &data, at, cost)
            .output()
            .expect("observe")
            .status
            .success());
    }
    let before = read_text(&data);
    let o = observe(&toml, &data, "1.0,0.0", "1e308")
        .output()
        .expect("observe");
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("trials.csv:4: cost 1e308 is too large"),
        "{}",
        stderr(&o)
    );
    assert_eq!(read_text(&data), before);

    std::fs::write(&data, before.clone() + "3,manual,1,0,1e308,\n").expect("hand edit");
    let suggest = vbo()
        .arg("suggest")
        .arg("--scenario")
        .arg(&toml)
        .arg("--data")
        .arg(&data)
        .output()
        .expect("suggest");
    assert_eq!(suggest.status.code(), Some(1));
    assert!(
        stderr(&suggest).contains("trials.csv:4: cost 1e308 is too large"),
        "{}",
        stderr(&suggest)
    );
}

/// The Fig. 1 scenario with a long EI phase (fits windowed), so a signal
/// sent a few trials in lands mid-run.
fn long_fig1(dir: &Path) -> PathBuf {
    let text = read_text(&scenario("fig1-synthetic-vbo.toml"))
        .replace("kind = \"ei\"\ncount = 10", "kind = \"ei\"\ncount = 60")
        .replace("[surrogate]", "[surrogate]\nmax_points = 15");
    let toml = dir.join("long.toml");
    std::fs::write(&toml, text).expect("write");
    toml
}

#[test]
fn sigterm_and_sigint_stop_after_a_whole_trial_and_resume_completes_the_same_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = long_fig1(dir.path());
    let run = |out: &Path, resume: bool| {
        let mut cmd = vbo();
        cmd.arg("run")
            .arg(&toml)
            .args(["--seed", "5", "--out"])
            .arg(out);
        if resume {
            cmd.arg("--resume");
        }
        cmd
    };
    let reference = dir.path().join("reference");
    assert!(run(&reference, false)
        .output()
        .expect("run")
        .status
        .success());

    for signal in ["TERM", "INT"] {
        let stopped = dir.path().join(signal);
        let mut child = run(&stopped, false)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn run");
        let journal = stopped.join("evaluations.csv");
        while std::fs::read_to_string(&journal).map_or(0, |t| t.lines().count()) < 14 {
            assert!(
                child.try_wait().expect("wait").is_none(),
                "the run ended early"
            );
            std::thread::yield_now();
        }
        let kill = Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status()
            .expect("kill");
        assert!(kill.success());
        let out = child.wait_with_output().expect("run ends");
        assert_eq!(out.status.code(), Some(1), "SIG{signal}: {}", stderr(&out));
        let err = stderr(&out);
        let k: usize = err
            .split("stopped after trial ")
            .nth(1)
            .and_then(|rest| rest.split(';').next())
            .and_then(|k| k.parse().ok())
            .unwrap_or_else(|| panic!("SIG{signal}: no stop message: {err}"));
        assert!(err.contains(&format!("stopped after trial {k}; --resume continues")));
        assert!((13..70).contains(&k), "SIG{signal}: stopped after {k}");
        assert_eq!(read_text(&journal).lines().count(), k + 1, "k whole trials");
        assert!(!stopped.join("model.json").exists());

        assert!(run(&stopped, true)
            .output()
            .expect("resume")
            .status
            .success());
        for file in ["evaluations.csv", "model.json", "selections.csv"] {
            assert_eq!(
                read_text(&stopped.join(file)),
                read_text(&reference.join(file)),
                "SIG{signal}: {file} differs"
            );
        }
    }
}

#[test]
fn model_files_with_unknown_fields_or_unwritable_names_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let run = vbo()
        .arg("run")
        .arg(scenario("fig1-synthetic-vbo.toml"))
        .arg("--out")
        .arg(dir.path())
        .output()
        .expect("run");
    assert!(run.status.success());
    let model = dir.path().join("model.json");
    let text = read_text(&model);
    let select = |path: &Path| {
        vbo()
            .arg("select")
            .arg("--model")
            .arg(path)
            .args(["--kappa", "1"])
            .output()
            .expect("select")
    };
    let extra = dir.path().join("extra.json");
    std::fs::write(&extra, text.replacen('{', "{\n  \"comment\": \"mine\",", 1)).expect("write");
    let o = select(&extra);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("is not a valid model file"),
        "{}",
        stderr(&o)
    );
    assert!(
        stderr(&o).contains("unknown field `comment`"),
        "{}",
        stderr(&o)
    );

    let comma = dir.path().join("comma.json");
    let renamed = text.replacen("\"x\"", "\"x,y\"", 1);
    assert_ne!(renamed, text);
    std::fs::write(&comma, renamed).expect("write");
    let o = select(&comma);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("\"x,y\""), "{}", stderr(&o));
}

#[test]
fn a_messages_numbers_are_short_and_the_acquisition_prefix_appears_once() {
    let text = read_text(&scenario("fig1-synthetic-vbo.toml"));
    let wide = text.replacen("low = 0.0", "low = 1e300", 1);
    assert_ne!(wide, text);
    let err = vbo::scenario::Scenario::parse(&wide, "s.toml")
        .expect_err("low > high")
        .to_string();
    assert!(err.contains("low (1e300)"), "{err}");

    let nested = vbo::optimizer::BoError::Acquisition(vbo::acquisition::AcquisitionError::Optim(
        vbo::optim::OptimError::UnknownCode(7),
    ))
    .to_string();
    assert_eq!(
        nested.matches("maximizing the acquisition failed").count(),
        1,
        "{nested}"
    );
}

#[test]
fn restart_counts_that_aborted_allocating_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = fit_data(dir.path(), 20);
    let fit = vbo()
        .arg("fit")
        .arg("--data")
        .arg(&data)
        .args(["--params", "x", "--restarts", "100000000000", "--out"])
        .arg(dir.path().join("m.json"))
        .output()
        .expect("fit");
    assert_eq!(fit.status.code(), Some(2), "{}", stderr(&fit));
    assert!(stderr(&fit).contains("--restarts"), "{}", stderr(&fit));

    let text = read_text(&scenario("fig1-synthetic-vbo.toml"));
    let many = text.replace(
        "[acquisition]\nrestarts = 25",
        "[acquisition]\nrestarts = 100000000000",
    );
    assert_ne!(many, text);
    let err = vbo::scenario::Scenario::parse(&many, "s.toml")
        .expect_err("too many restarts")
        .to_string();
    assert!(
        err.contains("`acquisition.restarts`: at most 10000 restarts"),
        "{err}"
    );
}
