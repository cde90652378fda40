//! Scenario text → `Scenario::parse` → what a run does first with it.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = vbo_fuzz::scenario(text);
    }
});
