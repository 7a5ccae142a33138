//! The `.npy` header parser on arbitrary bytes: never a panic, and every
//! header it accepts is self-consistent.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(h) = spinoff::npy::parse_header(Path::new("fuzz"), data) {
        assert!(h.data_offset <= data.len());
        assert!(h.data_len().is_some());
    }
    let _ = spinoff::npy::parse_raw_header(Path::new("fuzz"), data);
});
