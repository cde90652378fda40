//! Bytes as `evaluations.csv` → what `vbo run --resume` and `vbo suggest`
//! do with it, for one fixed two-parameter scenario.
#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

/// One journal file per fuzzing process (in memory where /dev/shm exists).
fn path() -> &'static PathBuf {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let shm = std::path::Path::new("/dev/shm");
        let dir = if shm.is_dir() {
            shm.to_owned()
        } else {
            std::env::temp_dir()
        };
        dir.join(format!("vbo-fuzz-journal-{}.csv", std::process::id()))
    })
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    static SCENARIO: OnceLock<vbo::scenario::Scenario> = OnceLock::new();
    let scenario = SCENARIO.get_or_init(vbo_fuzz::journal_scenario);
    let _ = vbo_fuzz::journal(data, scenario, path());
});
