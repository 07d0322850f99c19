//! Arbitrary bytes as `results.jsonl` text into the parse a resume and
//! `asperity report` share (`bench::record::parse_results`), and the rows
//! it keeps into the report's consumers: the CSV line, the label, the
//! groups by view and their frontiers. Any result is fine, a panic is a
//! bug.
#![no_main]

use asperity::bench::groups::{frontier_rows, groups};
use asperity::bench::record::{csv_line, label, parse_results};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let (rows, dropped) = parse_results(text);
    let lines = text.lines().filter(|l| !l.trim().is_empty()).count();
    assert_eq!(rows.len() + dropped.counts.values().sum::<usize>(), lines);
    for r in &rows {
        let _ = (csv_line(r), label(r));
    }
    for members in groups(&rows).values() {
        let _ = frontier_rows(members);
    }
});
