//! The evaluation journal: durable appends, exact read-back, torn lines,
//! header checks and the output-folder lock.

use std::io::Write;

use vbo::experiment::journal::{read, Holder, Journal, JournalError, Layout, Row, RunLock};

fn layout() -> Layout {
    Layout {
        parameters: vec!["t1".into(), "t2".into()],
        extras: vec!["reached".into()],
    }
}

fn row(i: usize) -> Row {
    Row {
        iteration: i,
        phase: "random".into(),
        theta: vec![0.1 * i as f64 + 1.0 / 3.0, std::f64::consts::PI / i as f64],
        cost: Some((i as f64).sqrt() * 1e-7),
        failure: None,
        extras: vec![if i.is_multiple_of(2) { "true" } else { "false" }.into()],
    }
}

#[test]
fn rows_read_back_bit_for_bit() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("evaluations.csv");
    let mut j = Journal::create(&path, layout()).expect("create");
    for i in 1..=5 {
        j.append(&row(i)).expect("append");
    }
    drop(j);
    let text = std::fs::read_to_string(&path).expect("read");
    assert!(
        text.starts_with("iteration,phase,t1,t2,cost,failure,reached\n"),
        "{text}"
    );
    let back = read(&path, &layout()).expect("read back");
    assert!(back.torn.is_none());
    assert_eq!(back.rows.len(), 5);
    for (i, r) in back.rows.iter().enumerate() {
        let want = row(i + 1);
        assert_eq!(r, &want);
        assert_eq!(r.cost.map(f64::to_bits), want.cost.map(f64::to_bits));
    }
}

#[test]
fn an_existing_journal_is_not_overwritten() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("evaluations.csv");
    let mut j = Journal::create(&path, layout()).expect("create");
    j.append(&row(1)).expect("append");
    drop(j);
    assert!(matches!(
        Journal::create(&path, layout()),
        Err(JournalError::Exists { .. })
    ));
    assert_eq!(read(&path, &layout()).expect("intact").rows.len(), 1);
}

#[test]
fn a_torn_last_line_is_dropped_and_cut_on_resume() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("evaluations.csv");
    let mut j = Journal::create(&path, layout()).expect("create");
    j.append(&row(1)).expect("append");
    j.append(&row(2)).expect("append");
    drop(j);
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(&path)
        .expect("open");
    f.write_all(b"3,random,0.5,0.2").expect("tear");
    drop(f);
    let seen = read(&path, &layout()).expect("reads");
    assert_eq!(seen.rows.len(), 2);
    assert_eq!(seen.torn.as_deref(), Some("3,random,0.5,0.2"));
    let (mut j, contents) = Journal::resume(&path, layout()).expect("resume");
    assert_eq!(contents.rows.len(), 2);
    j.append(&row(3)).expect("append");
    drop(j);
    let back = read(&path, &layout()).expect("reads");
    assert!(back.torn.is_none());
    assert_eq!(back.rows, vec![row(1), row(2), row(3)]);
}

#[test]
fn a_bad_row_in_the_middle_is_an_error_with_its_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("evaluations.csv");
    std::fs::write(
        &path,
        "iteration,phase,t1,t2,cost,failure,reached\n1,random,0.1,0.2,1.0,,true\n2,random,0.1,oops,1.0,,true\n3,random,0.1,0.2,1.0,,true\n",
    )
    .expect("write");
    let err = read(&path, &layout()).expect_err("bad number");
    let msg = err.to_string();
    assert!(msg.contains(":3:") && msg.contains("`t2`"), "{msg}");
    std::fs::write(
        &path,
        "iteration,phase,t1,t2,cost,failure,reached\n1,random,0.1,0.2,NaN,,true\n",
    )
    .expect("write");
    assert!(read(&path, &layout())
        .expect_err("NaN cost")
        .to_string()
        .contains("not finite"));
}

#[test]
fn a_different_header_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("evaluations.csv");
    std::fs::write(&path, "iteration,phase,t1,cost\n1,random,0.1,1.0\n").expect("write");
    assert!(matches!(
        read(&path, &layout()),
        Err(JournalError::Header { .. })
    ));
    assert!(Journal::resume(&path, layout()).is_err());
}

#[test]
fn non_finite_costs_are_refused_and_nothing_is_lost() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("evaluations.csv");
    let mut j = Journal::create(&path, layout()).expect("create");
    j.append(&row(1)).expect("append");
    let mut nan = row(2);
    nan.cost = Some(f64::NAN);
    let err = j.append(&nan).expect_err("NaN refused");
    assert!(err.to_string().contains("non-finite cost"), "{err}");
    nan.cost = Some(f64::INFINITY);
    assert!(j.append(&nan).is_err());
    drop(j);
    assert_eq!(read(&path, &layout()).expect("intact").rows, vec![row(1)]);
}

#[test]
fn a_second_run_on_one_folder_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let first = RunLock::acquire(dir.path(), Holder::Run).expect("first lock");
    // flock locks are per open file description, so a second open in this
    // process conflicts just as another process would.
    let second = RunLock::acquire(dir.path(), Holder::Run);
    assert!(
        matches!(second, Err(JournalError::Locked { .. })),
        "{second:?}"
    );
    drop(first);
    RunLock::acquire(dir.path(), Holder::Run).expect("free again");
}

#[test]
fn failed_trials_read_back_with_their_reason_on_one_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("evaluations.csv");
    let mut j = Journal::create(&path, layout()).expect("create");
    let mut skipped = row(1);
    skipped.cost = None;
    skipped.failure = Some("the robot fell,\nhard: \"motor 3\"".into());
    skipped.extras = vec![String::new()];
    let mut penalized = row(2);
    penalized.cost = Some(5.0);
    penalized.failure = Some("timeout".into());
    j.append(&skipped).expect("a failed trial without a cost");
    j.append(&penalized).expect("a failed trial with a penalty");
    j.append(&row(3)).expect("append");
    let mut neither = row(4);
    neither.cost = None;
    let err = j.append(&neither).expect_err("no cost and no reason");
    assert!(err.to_string().contains("must say why"), "{err}");
    drop(j);

    let text = std::fs::read_to_string(&path).expect("read");
    assert_eq!(text.lines().count(), 4, "one line per trial: {text}");
    let back = read(&path, &layout()).expect("read back");
    assert_eq!(back.rows[0].cost, None);
    assert_eq!(
        back.rows[0].failure.as_deref(),
        Some("the robot fell, hard: \"motor 3\"")
    );
    assert_eq!(back.rows[0].extras, vec![String::new()]);
    assert_eq!(back.rows[1], penalized);
    assert_eq!(back.rows[2], row(3));

    std::fs::write(
        &path,
        "iteration,phase,t1,t2,cost,failure,reached\n1,random,0.1,0.2,,,true\n",
    )
    .expect("write");
    let err = read(&path, &layout()).expect_err("an empty cost needs a reason");
    assert!(err.to_string().contains(":2:"), "{err}");
}

#[test]
fn a_non_utf8_journal_is_reported_at_its_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("evaluations.csv");
    let mut j = Journal::create(&path, layout()).expect("create");
    j.append(&row(1)).expect("append");
    j.append(&row(2)).expect("append");
    drop(j);
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(&path)
        .expect("open");
    file.write_all(b"3,random,0.1,0.2,0.5,,tr\xffue\n")
        .expect("a bad byte");
    let err = read(&path, &layout()).expect_err("not UTF-8");
    assert!(matches!(err, JournalError::Row { line: 4, .. }), "{err}");
}

#[test]
fn a_made_up_phase_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("evaluations.csv");
    let mut j = Journal::create(&path, layout()).expect("create");
    j.append(&row(1)).expect("append");
    j.append(&Row {
        phase: "guesswork".into(),
        ..row(2)
    })
    .expect("append");
    drop(j);
    let err = read(&path, &layout()).expect_err("unknown phase");
    assert!(
        matches!(&err, JournalError::Row { line: 3, message, .. } if message.contains("guesswork")),
        "{err}"
    );
}

#[test]
fn every_phase_a_scenario_can_name_is_a_journal_phase() {
    use vbo::optimizer::Selection;
    for s in [
        Selection::Random,
        Selection::Ei {
            xi: 1.0,
            epsilon: 0.0,
        },
        Selection::Cb { kappa: 1.0 },
        Selection::RandomizedCb,
        Selection::Eri {
            kappa: 1.0,
            xi0: 0.0,
        },
    ] {
        assert!(
            vbo::experiment::journal::PHASES.contains(&s.name()),
            "{}",
            s.name()
        );
    }
    // A failed policy run again: the phase src/reference/files.md names
    // (tests/failures.rs checks that a retry run writes it).
    assert!(vbo::experiment::journal::PHASES.contains(&"retry"));
}

/// Issue #18 item 1: an observe waits for another observe's lock and, when
/// the holder keeps it past the patience, gives up with `Busy` naming the
/// holder; a run's lock is refused at once, without waiting.
#[test]
fn an_observe_gives_up_on_a_lock_held_too_long_and_names_the_holder() {
    let dir = tempfile::tempdir().expect("tempdir");
    let held = RunLock::acquire(dir.path(), Holder::Observe).expect("first lock");
    let start = std::time::Instant::now();
    let err = RunLock::wait(
        dir.path(),
        Holder::Observe,
        std::time::Duration::from_secs(1),
    )
    .expect_err("the lock is held");
    assert!(
        start.elapsed() >= std::time::Duration::from_secs(1),
        "it waited"
    );
    match &err {
        JournalError::Busy {
            holder, seconds, ..
        } => {
            assert!(holder.contains("vbo observe"), "{holder}");
            assert!(holder.contains(&std::process::id().to_string()), "{holder}");
            assert_eq!(*seconds, 1);
        }
        other => panic!("expected Busy, got {other:?}"),
    }
    assert!(
        err.to_string().contains("still in use by vbo observe"),
        "{err}"
    );
    drop(held);
    RunLock::wait(
        dir.path(),
        Holder::Observe,
        std::time::Duration::from_secs(1),
    )
    .expect("free once the holder is gone");

    // Locked, not Busy: refused without waiting out the patience.
    let run = RunLock::acquire(dir.path(), Holder::Run).expect("run lock");
    let err = RunLock::wait(
        dir.path(),
        Holder::Observe,
        std::time::Duration::from_secs(600),
    )
    .expect_err("a run holds it");
    assert!(matches!(err, JournalError::Locked { .. }), "{err:?}");
    drop(run);
}
