//! `.shd` shade tables: parse, and every accepted table holds 32 values in 0..=1.
#![no_main]

use std::path::Path;

use crusher::shade::ShadeTable;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(table) = ShadeTable::parse(Path::new("fuzz.shd"), text) {
        assert!(table.texels.iter().all(|v| (0.0..=1.0).contains(v)));
    }
});
