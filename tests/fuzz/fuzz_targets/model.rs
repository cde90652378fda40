//! `model.json` text → `Model::from_json` → predictions and a CB selection.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = vbo_fuzz::model(text);
    }
});
