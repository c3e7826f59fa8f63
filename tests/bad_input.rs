//! The bad-input tables of `docs/ROBUSTNESS.md`, run row by row: each command must exit with
//! code 2, print exactly one `error:` line containing the documented text (and no panic,
//! validation message or other problem), and leave nothing in its output directory. Rows of an
//! `argument error` table are clap's whole message instead: the text (`\n` for a line break)
//! may be on any of its lines, and it must point to `--help`.
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly on the first unexpected error"
)]

mod common;

use std::path::{Path, PathBuf};

/// One row of a table: environment assignments, the arguments after `crusher`, and the text
/// its error line (or, for an argument error, its message) must contain.
#[derive(Debug)]
struct Row {
    line: usize,
    argument_error: bool,
    env: Vec<(String, String)>,
    args: Vec<String>,
    expected: String,
}

/// Every row of every `| command | error |` table in `text`.
fn rows(text: &str) -> Vec<Row> {
    let mut rows = Vec::new();
    let mut in_table = false;
    let mut argument_error = false;
    for (index, line) in text.lines().enumerate() {
        let line = line.trim();
        if line == "| command | error |" || line == "| command | argument error |" {
            in_table = true;
            argument_error = line.ends_with("argument error |");
            continue;
        }
        if !line.starts_with('|') {
            in_table = false;
            continue;
        }
        if !in_table || line.starts_with("|---") {
            continue;
        }
        let cells: Vec<&str> = line.trim_matches('|').split(" | ").map(str::trim).collect();
        assert_eq!(cells.len(), 2, "line {}: a row needs two cells", index + 1);
        let command = cells[0]
            .strip_prefix('`')
            .and_then(|c| c.strip_suffix('`'))
            .unwrap_or_else(|| panic!("line {}: the command is not `code`", index + 1));
        let expected = cells[1]
            .strip_prefix("`` ")
            .and_then(|c| c.strip_suffix(" ``"))
            .unwrap_or_else(|| panic!("line {}: the error is not `` code ``", index + 1));
        let mut env = Vec::new();
        let mut words = command.split_whitespace().peekable();
        while let Some((name, value)) = words.peek().and_then(|w| w.split_once('=')) {
            env.push((name.to_string(), value.to_string()));
            words.next();
        }
        assert_eq!(
            words.next(),
            Some("crusher"),
            "line {}: rows run crusher",
            index + 1
        );
        rows.push(Row {
            line: index + 1,
            argument_error,
            env,
            args: words.map(str::to_string).collect(),
            expected: expected.replace("\\n", "\n"),
        });
    }
    rows
}

/// Every file under `dir`, recursively.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    if let Ok(entries) = std::fs::read_dir(dir) {
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                found.extend(files_under(&path));
            } else {
                found.push(path);
            }
        }
    }
    found
}

#[test]
fn every_documented_bad_input_fails_as_documented() {
    // Some rows open the device (size limits, injected faults); like the GPU tests, the table
    // is skipped only where no Vulkan device exists and CI is unset.
    if common::gpu().is_none() {
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("docs/ROBUSTNESS.md")).unwrap();
    let rows = rows(&doc);
    assert!(rows.len() >= 60, "only {} rows found", rows.len());
    let scratch = std::env::temp_dir().join(format!("crusher-bad-input-{}", std::process::id()));
    let mut failures = Vec::new();
    for row in &rows {
        let out = scratch.join(format!("row-{}", row.line));
        let _ = std::fs::remove_dir_all(&out);
        std::fs::create_dir_all(&out).unwrap();
        let args: Vec<String> = row
            .args
            .iter()
            .map(|a| a.replace("OUT", &out.display().to_string()))
            .collect();
        let mut command = common::crusher_command();
        command.current_dir(root).args(&args).envs(row.env.clone());
        let output = command.output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
        let left = files_under(&out);
        let mut problems = Vec::new();
        if output.status.code() != Some(2) {
            problems.push(format!("exit status {}", output.status));
        }
        if errors.len() != 1 {
            problems.push(format!("{} `error:` lines", errors.len()));
        }
        if row.argument_error {
            if !stderr.contains(&row.expected) {
                problems.push(format!("the message does not contain `{}`", row.expected));
            }
            if !stderr.contains("For more information, try '--help'.") {
                problems.push("no pointer to --help".into());
            }
        } else if !errors.iter().any(|e| e.contains(&row.expected)) {
            problems.push(format!("no error line contains `{}`", row.expected));
        }
        if stderr.contains("panicked") || stderr.contains("internal error") {
            problems.push("a panic".into());
        }
        if stderr.lines().any(|l| l.starts_with("warn:")) {
            problems.push("a warning".into());
        }
        if !left.is_empty() {
            problems.push(format!("left {left:?}"));
        }
        if !problems.is_empty() {
            failures.push(format!(
                "docs/ROBUSTNESS.md:{}: crusher {}: {}\n  stderr: {}",
                row.line,
                row.args.join(" "),
                problems.join(", "),
                stderr.trim()
            ));
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_table_parser_reads_code_cells_and_environment() {
    let text = "| command | error |\n|---|---|\n\
                | `A=1 crusher render --out OUT/x.png` | `` `x` is bad `` |\n\nprose | not a row\n";
    let one_line_rows = rows(text);
    assert_eq!(one_line_rows.len(), 1);
    let row = &one_line_rows[0];
    assert_eq!(row.env, vec![("A".to_string(), "1".to_string())]);
    assert_eq!(row.args, ["render", "--out", "OUT/x.png"]);
    assert_eq!(row.expected, "`x` is bad");
    assert!(!row.argument_error);
    let text = "| command | argument error |\n|---|---|\n| `crusher x` | `` a\\n  b `` |\n";
    let argument_rows = rows(text);
    assert!(argument_rows[0].argument_error);
    assert_eq!(argument_rows[0].expected, "a\n  b");
}
