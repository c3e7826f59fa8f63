//! README's samples are real: the `compare` table it shows is what the command it shows
//! prints, and every repository file its examples name is in a clone.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use std::path::Path;

fn readme() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap()
}

#[test]
fn the_compare_sample_is_what_compare_prints() {
    if common::gpu().is_none() {
        return;
    }
    let text = readme();
    let command = "crusher compare --scene lander --frame 40 --modes top4,top4-cont,full64,exact";
    assert!(text.contains(command), "README no longer shows `{command}`");
    let start = text.find("```\ncompare: lander frame 40").unwrap() + 4;
    let sample: Vec<&str> = text[start..]
        .lines()
        .take_while(|l| !l.starts_with("```"))
        .collect();
    let dir = common::temp_dir("readme", "compare");
    let mut args: Vec<&str> = command.split_whitespace().skip(1).collect();
    args.extend(["--out", dir.to_str().unwrap()]);
    let output = common::crusher_command().args(&args).output().unwrap();
    common::assert_clean_run(&output);
    let printed = String::from_utf8(output.stdout).unwrap();
    let printed: Vec<&str> = printed.lines().collect();
    assert_eq!(
        sample, printed,
        "README's compare sample is not what it prints"
    );
}

#[test]
fn every_repository_file_the_examples_name_is_in_a_clone() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = readme();
    let mut missing = Vec::new();
    for word in text.split(|c: char| c.is_whitespace() || c == '`' || c == '(' || c == ')') {
        let named = [
            "assets/",
            "tests/data/",
            "tests/bad-input/",
            "benches/",
            "tools/",
            "docs/",
        ]
        .iter()
        .any(|prefix| word.starts_with(prefix));
        // A link's anchor is not part of the file's name.
        let word = word.split('#').next().unwrap_or(word);
        let word = word.trim_end_matches([',', '.', ';', ':']);
        if named && !word.contains('*') && !root.join(word).exists() {
            missing.push(word.to_string());
        }
    }
    assert!(
        missing.is_empty(),
        "README names files a clone lacks: {missing:?}"
    );
}
