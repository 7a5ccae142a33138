//! The manifest parser on arbitrary text: never a panic, and a manifest it
//! accepts serialises and parses back to itself.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use spinoff::manifest::Manifest;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(m) = Manifest::parse(Path::new("fuzz.toml"), text) {
        let again = Manifest::parse(Path::new("fuzz.toml"), &m.to_toml())
            .expect("a valid manifest re-parses");
        assert_eq!(again, m);
    }
});
