//! `assets/scenes/example.toml`, the commented example of every scene field, tells the truth
//! about defaults: each value in it is the default unless its comment says `default: X`.

use super::field_lines::line_of;
use super::file::SceneFile;

/// `assets/scenes/example.toml` says it shows defaults where they exist: every value in it
/// outside `[[...]]` examples is the default, or its comment says `default: X` (X, where it
/// is a TOML value, is the default).
#[test]
fn every_value_example_toml_shows_is_the_default_or_says_which_is() {
    let text = include_str!("../../assets/scenes/example.toml");
    let example: toml::Table = toml::from_str(text).unwrap();
    let defaults =
        toml::Table::try_from(SceneFile::parse("d", "model = \"builtin:taxi\"\n").unwrap())
            .unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut problems = Vec::new();
    check_defaults(&example, Some(&defaults), "", text, &lines, &mut problems);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

fn check_defaults(
    example: &toml::Table,
    defaults: Option<&toml::Table>,
    prefix: &str,
    text: &str,
    lines: &[&str],
    problems: &mut Vec<String>,
) {
    for (key, value) in example {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        let default = defaults.and_then(|d| d.get(key));
        if let toml::Value::Table(table) = value {
            let inner = default.and_then(toml::Value::as_table);
            check_defaults(table, inner, &path, text, lines, problems);
            continue;
        }
        let is_examples = matches!(value, toml::Value::Array(items)
            if items.first().is_some_and(toml::Value::is_table));
        if is_examples || key == "model" {
            continue;
        }
        // A field without a default in the file (an optional one, resolved later: the
        // lattice's dims, the camera) has its default in its comment's words.
        let Some(default) = default else {
            continue;
        };
        let line = line_of(text, &path).unwrap();
        let comment = lines[line - 1].split_once(" #").map_or("", |(_, c)| c);
        match comment.split_once("default:") {
            Some((_, said)) => {
                let said = said.trim().trim_end_matches(')').trim();
                if let Ok(parsed) = toml::from_str::<toml::Table>(&format!("v = {said}"))
                    && !parsed.get("v").is_some_and(|v| same_value(v, default))
                {
                    problems.push(format!(
                        "example.toml:{line}: `{path}` says default {said}, but it is {default:?}"
                    ));
                }
            }
            None if !same_value(value, default) => problems.push(format!(
                "example.toml:{line}: `{path}` = {value:?} is not the default ({default:?}) and does not say so"
            )),
            None => {}
        }
    }
}

/// Equal, numbers to f32's precision (some fields are f32: 0.62 comes back 0.6200000047...).
fn same_value(a: &toml::Value, b: &toml::Value) -> bool {
    use toml::Value::{Array, Float, Integer};
    match (a, b) {
        (Float(x), Float(y)) => (x - y).abs() <= 1e-6 * x.abs().max(y.abs()).max(1.0),
        (Integer(x), Float(y)) | (Float(y), Integer(x)) => *x as f64 == *y,
        (Array(x), Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same_value(a, b))
        }
        _ => a == b,
    }
}
