//! The CSV tokenizer on arbitrary lines: never a panic, field ranges in
//! bounds and in order.
#![no_main]

use libfuzzer_sys::fuzz_target;
use spinoff::import::csv::{self, Delimiter};

fuzz_target!(|data: &[u8]| {
    let lines: Vec<&[u8]> = data.split(|&b| b == b'\n').take(16).collect();
    let _ = csv::sniff(&lines);
    let mut ranges = Vec::new();
    for delim in [
        Delimiter::Byte(b','),
        Delimiter::Byte(b';'),
        Delimiter::Whitespace,
    ] {
        for line in &lines {
            if csv::split(line, delim, &mut ranges).is_ok() {
                let mut end = 0;
                for &(a, b) in &ranges {
                    assert!(end <= a && a <= b && b <= line.len());
                    end = b;
                    let _ = csv::number_f64(&line[a..b]);
                    let _ = csv::number_f32(&line[a..b]);
                    let _ = csv::text(&line[a..b]);
                }
            }
        }
    }
});
