//! Where a field path (`event[1].mass`, `skeleton.bone[1].parent`) is in a scene's TOML text:
//! the line of its key, or of its `[[table]]` element, read from the parsed text's spans. Scene
//! errors name that line, also for checks made after parsing.

use crate::Error;

/// The 1-based line of byte `offset` in `text`.
pub(crate) fn line_at(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The 1-based line in TOML `text` of what a field `path` (`event[1].mass`, `simulation.ks`,
/// `skeleton.bone.fore.parent`: the `[[skeleton.bone]]` named `fore`) names: the deepest key,
/// or `[[table]]` element, of the path that the text has. `None` when the text does not parse
/// or has not even the first key.
pub(crate) fn line_of(text: &str, path: &str) -> Option<usize> {
    use toml::de::DeValue;
    let root = toml::de::DeTable::parse(text).ok()?;
    let mut current: &DeValue<'_> = &DeValue::Table(root.into_inner());
    let mut found = None;
    for segment in path_segments(path) {
        let next = match (segment, current) {
            (PathSegment::Key(name), DeValue::Table(table)) => table
                .iter()
                .find(|(key, _)| key.get_ref().as_ref() == name)
                // A key's own line: for `[section]` the header, for `a = [` the line it opens.
                .map(|(key, value)| (key.span().start, value.get_ref())),
            (PathSegment::Index(index), DeValue::Array(array)) => array
                .get(index)
                .map(|item| (item.span().start, item.get_ref())),
            // `skeleton.bone.fore`: the `[[skeleton.bone]]` whose `name` is `fore`.
            (PathSegment::Key(name), DeValue::Array(array)) => array
                .iter()
                .find(|item| match item.get_ref() {
                    DeValue::Table(table) => table.iter().any(|(key, value)| {
                        key.get_ref().as_ref() == "name"
                            && matches!(value.get_ref(), DeValue::String(s) if s.as_ref() == name)
                    }),
                    _ => false,
                })
                .map(|item| (item.span().start, item.get_ref())),
            _ => None,
        };
        let Some((offset, value)) = next else {
            break;
        };
        found = Some(line_at(text, offset));
        current = value;
    }
    found
}

/// A part of a field path: a key or an array index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PathSegment<'a> {
    Key(&'a str),
    Index(usize),
}

/// `event[1].mass` as `event`, `1`, `mass`.
fn path_segments(path: &str) -> Vec<PathSegment<'_>> {
    let mut segments = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = part.split_once('[').map_or((part, ""), |(n, r)| (n, r));
        if !name.is_empty() {
            segments.push(PathSegment::Key(name));
        }
        while let Some((index, after)) = rest.split_once(']') {
            match index.parse() {
                Ok(index) => segments.push(PathSegment::Index(index)),
                Err(_) => return segments,
            }
            rest = after.strip_prefix('[').unwrap_or(after);
        }
    }
    segments
}

/// `error` with the line of its field added where it is a field error about `source`, whose
/// TOML is `text` (the scene's checks run after parsing and know the field, not the line).
pub(crate) fn with_field_line(error: Error, source: &str, text: &str) -> Error {
    match error {
        Error::Field {
            source_name,
            field,
            reason,
        } if source_name == source => {
            let source_name = match line_of(text, &field) {
                Some(line) => format!("{source}:{line}"),
                None => source_name,
            };
            Error::Field {
                source_name,
                field,
                reason,
            }
        }
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_paths_find_the_line_of_their_key_or_table() {
        let text = "model = \"x\"\n[simulation]\nks = 1.0\ngravity = [\n  0.0,\n  1.0,\n]\n\n\
                    [[event]]\nkind = \"meteor\"\n\n[[event]]\nkind = \"pin\"\nmass = -1\n";
        assert_eq!(line_of(text, "model"), Some(1));
        assert_eq!(line_of(text, "simulation"), Some(2));
        assert_eq!(line_of(text, "simulation.ks"), Some(3));
        assert_eq!(line_of(text, "simulation.gravity"), Some(4));
        assert_eq!(line_of(text, "simulation.gravity[1]"), Some(6));
        assert_eq!(line_of(text, "event[0]"), Some(9));
        assert_eq!(line_of(text, "event[1]"), Some(12));
        assert_eq!(line_of(text, "event[1].mass"), Some(14));
        // The deepest part found: the second event has no `radius`.
        assert_eq!(line_of(text, "event[1].radius"), Some(12));
        assert_eq!(line_of(text, "camera.eye"), None);
        let bones = "[[bone]]\nname = \"upper\"\n[[bone]]\nname = \"fore\"\nparent = \"uper\"\n";
        assert_eq!(line_of(bones, "bone.fore.parent"), Some(5));
        assert_eq!(line_of(bones, "bone[1].parent"), Some(5));
        assert_eq!(line_of("model = [", "model"), None);
    }
}
