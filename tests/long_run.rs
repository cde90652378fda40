//! A 1,000-trial run completes with flat memory: the heap bytes in use, and
//! the process's resident set, hardly grow between trial 200 and trial 1000
//! (the data themselves add about 50 bytes per trial), with one trial in ten
//! failing and skipped on the way. Every EI trial fits the VHGP and
//! maximizes EI, with the fewest restarts that exercise both and a window
//! of the latest 10 trials (memory, not the optimum, is what is measured:
//! a model kept per trial, about 2.3 KB at this size, grows the heap by
//! 1.8 MB over the 800 trials, 23 times the bound below, seen once with a
//! `mem::forget` of each batch's model).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use vbo::experiment::{self, Event, RunOptions};
use vbo::scenario::Scenario;

/// The system allocator, counting the bytes currently allocated.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded unchanged to the system allocator; the
// counter is only bookkeeping.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size(), Ordering::Relaxed);
        // SAFETY: the caller upholds `alloc`'s contract for `layout`.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: `ptr` was allocated by `alloc` above with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_add(new_size, Ordering::Relaxed);
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: as for `alloc` and `dealloc`; `realloc` keeps `ptr` valid
        // on failure, and the caller then still owns `layout.size()` bytes,
        // which the counter slightly misstates only on that failure path.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The resident set of this process in KiB (Linux).
fn rss_kib() -> usize {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS")
}

const SCENARIO: &str = r#"
name = "long-run"

[objective]
kind = "two_minima"
failure_rate = 0.1

[[parameters]]
name = "x"
low = 0.0
high = 1.0

[surrogate]
kind = "vhgp"
restarts = 1
max_points = 10

[[phases]]
kind = "random"
count = 10

[[phases]]
kind = "ei"
count = 990
xi = 1.0
epsilon = 0.2

[acquisition]
restarts = 2

[report]
kappas = [1.5, -1.5]

[failures]
policy = "skip"
"#;

#[test]
fn a_thousand_trials_run_in_flat_memory() {
    let scenario = Scenario::parse(SCENARIO, "long-run.toml").expect("scenario");
    let dir = tempfile::tempdir().expect("tempdir");
    let options = RunOptions {
        seed: 1,
        out: dir.path().to_owned(),
        resume: false,
        force: false,
        stop: None,
    };
    // (trial, heap bytes in use, resident KiB) every 100 trials.
    let mut samples: Vec<(usize, usize, usize)> = Vec::new();
    let mut failures = 0;
    let mut record = |iteration: usize| {
        if iteration.is_multiple_of(100) {
            samples.push((iteration, LIVE.load(Ordering::Relaxed), rss_kib()));
        }
    };
    let summary = experiment::run(&scenario, &options, &mut |event| match event {
        Event::Trial { iteration, .. } => record(*iteration),
        Event::Failed { iteration, .. } => {
            failures += 1;
            record(*iteration);
        }
        _ => {}
    })
    .expect("a thousand trials");
    assert_eq!(summary.trials, 1000);
    assert!((60..=140).contains(&failures), "{failures} failures");
    let csv = std::fs::read_to_string(&summary.evaluations).expect("journal");
    assert_eq!(csv.lines().count(), 1001);

    for s in &samples {
        eprintln!("trial {:4}: heap {:8} B, RSS {:6} KiB", s.0, s.1, s.2);
    }
    let at = |trial: usize| {
        *samples
            .iter()
            .find(|s| s.0 == trial)
            .expect("a sample every 100 trials")
    };
    let (early, late) = (at(200), at(1000));
    let heap_growth = late.1 as f64 - early.1 as f64;
    // 800 trials of a 1-D policy: a Vec<f64> of one value and a cost each,
    // about 50 bytes; a model or journal buffer kept per trial would be
    // kilobytes.
    assert!(
        heap_growth < 800.0 * 100.0,
        "the heap grew by {heap_growth} B over 800 trials"
    );
    let rss_growth = late.2 as f64 - early.2 as f64;
    assert!(
        rss_growth < 4096.0,
        "the resident set grew by {rss_growth} KiB over 800 trials"
    );
}

#[test]
fn max_points_fits_the_latest_trials_only() {
    let text = SCENARIO.replace("max_points = 10", "max_points = 5");
    let scenario = Scenario::parse(&text, "window.toml").expect("scenario");
    let mut optimizer = vbo::optimizer::Optimizer::new(scenario.settings().clone(), 2);
    let xs: Vec<f64> = (0..12).map(|i| (i as f64 + 0.5) / 12.0).collect();
    for (i, &x) in xs.iter().enumerate() {
        optimizer.observe(&[x], (i as f64).sin()).expect("observe");
    }
    let model = optimizer.fit().expect("fit");
    let latest: Vec<Vec<f64>> = xs[7..].iter().map(|&x| vec![x]).collect();
    assert_eq!(model.x(), latest.as_slice());
    let costs: Vec<f64> = (7..12).map(|i| (i as f64).sin()).collect();
    assert_eq!(model.y(), costs.as_slice());
}
