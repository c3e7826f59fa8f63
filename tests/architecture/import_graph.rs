//! Which source file of the library needs which: a small reader of Rust's paths, enough to find
//! import circles between files.
//!
//! A file needs another when it names an item (fn, type, const, static, trait, macro) defined
//! there: by a `use` whose name the file then uses, or by a path in its code (`crate::a::b::f()`,
//! `super::Thing`, `child::g()`, `alias::Item`). Re-exports are followed to the file that
//! defines the item, so a `mod.rs` that only re-exports its children (`pub use child::Thing;`)
//! needs none of them, and a child naming `super::Thing` needs the sibling that defines it.
//! Declaring a module (`mod child;`) is structure, not a need. Comments and string literals are
//! skipped; names of other crates resolve to nothing.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Ident(String),
    PathSep,
    Open,
    Close,
    Semi,
    Comma,
    Star,
    Other,
}

/// Rust's tokens as far as paths need them, each with its line; comments, strings and
/// characters dropped.
fn tokens(text: &str) -> Vec<(Token, usize)> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line) = (0, 1);
    let at = |i: usize| chars.get(i).copied().unwrap_or('\0');
    while i < chars.len() {
        let c = chars[i];
        if c == '\n' {
            line += 1;
            i += 1;
        } else if c.is_whitespace() {
            i += 1;
        } else if c == '/' && at(i + 1) == '/' {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            loop {
                if i >= chars.len() {
                    break;
                }
                if chars[i] == '/' && at(i + 1) == '*' {
                    depth += 1;
                    i += 2;
                } else if chars[i] == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    if chars[i] == '\n' {
                        line += 1;
                    }
                    i += 1;
                }
            }
        } else if c == '"'
            || ((c == 'r' || c == 'b') && (at(i + 1) == '"' || at(i + 1) == '#'))
            || (c == 'b' && at(i + 1) == 'r' && (at(i + 2) == '"' || at(i + 2) == '#'))
        {
            // A string: plain ("..." with escapes) or raw (r#"..."#, any number of #).
            let mut j = i;
            while chars[j] == 'b' || chars[j] == 'r' {
                j += 1;
            }
            let raw = chars[i..j].contains(&'r');
            let mut hashes = 0;
            while at(j) == '#' {
                hashes += 1;
                j += 1;
            }
            if at(j) != '"' {
                // `r#ident`: a raw identifier, not a string.
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= chars.len() {
                    break;
                }
                let d = chars[j];
                if d == '\n' {
                    line += 1;
                }
                if !raw && d == '\\' {
                    if at(j + 1) == '\n' {
                        line += 1;
                    }
                    j += 2;
                    continue;
                }
                if d == '"' && (0..hashes).all(|h| at(j + 1 + h) == '#') {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            i = j;
        } else if c == '\'' {
            // A character ('x', '\n', '\u{..}') or a lifetime ('a), which is skipped.
            if at(i + 1) == '\\' {
                let mut j = i + 3;
                while j < chars.len() && chars[j] != '\'' {
                    j += 1;
                }
                i = j + 1;
            } else if at(i + 2) == '\'' {
                i += 3;
            } else {
                i += 1;
                while at(i).is_alphanumeric() || at(i) == '_' {
                    i += 1;
                }
            }
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            while at(i).is_alphanumeric() || at(i) == '_' {
                i += 1;
            }
            out.push((Token::Ident(chars[start..i].iter().collect()), line));
        } else if c.is_ascii_digit() {
            while at(i).is_alphanumeric()
                || at(i) == '_'
                || at(i) == '.' && at(i + 1).is_ascii_digit()
            {
                i += 1;
            }
        } else {
            let token = match c {
                ':' if at(i + 1) == ':' => {
                    i += 1;
                    Token::PathSep
                }
                '{' => Token::Open,
                '}' => Token::Close,
                ';' => Token::Semi,
                ',' => Token::Comma,
                '*' => Token::Star,
                _ => Token::Other,
            };
            out.push((token, line));
            i += 1;
        }
    }
    out
}

/// A `use` of one name (or a glob) with its full path as written.
#[derive(Debug, Clone)]
struct Import {
    path: Vec<String>,
    /// The name it binds; `None` for a glob.
    name: Option<String>,
    line: usize,
}

/// What a module (a file, or an inline `mod x { }` within one) holds.
#[derive(Debug, Default)]
struct Scope {
    file: usize,
    items: BTreeSet<String>,
    imports: Vec<Import>,
    /// Paths in code: their segments and line.
    paths: Vec<(Vec<String>, usize)>,
    /// Every identifier in code outside `use` statements, with its first line.
    names: BTreeMap<String, usize>,
}

const ITEM_KEYWORDS: [&str; 8] = [
    "fn", "struct", "enum", "trait", "type", "const", "static", "union",
];

/// One edge's evidence: the line in the needing file.
pub type Edges = BTreeMap<(usize, usize), usize>;

pub struct Graph {
    pub files: Vec<PathBuf>,
    scopes: HashMap<Vec<String>, Scope>,
    pub edges: Edges,
}

/// The module path of a file under `src` (`ffd/fast.rs` → `[ffd, fast]`, `ffd/mod.rs` → `[ffd]`).
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let relative = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = relative
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(parts.last().map(String::as_str), Some("mod" | "lib")) {
        parts.pop();
    }
    parts
}

/// Parse a use tree from `toks[*at]` to its `;`, pushing every import it makes.
fn use_tree(toks: &[(Token, usize)], at: &mut usize, prefix: Vec<String>, out: &mut Vec<Import>) {
    let mut path = prefix;
    let line = toks.get(*at).map_or(0, |t| t.1);
    loop {
        match toks.get(*at).map(|t| &t.0) {
            Some(Token::Ident(name)) if name != "as" => {
                path.push(name.clone());
                *at += 1;
            }
            Some(Token::PathSep) => *at += 1,
            Some(Token::Star) => {
                *at += 1;
                out.push(Import {
                    path,
                    name: None,
                    line,
                });
                return;
            }
            Some(Token::Open) => {
                *at += 1;
                loop {
                    match toks.get(*at).map(|t| &t.0) {
                        Some(Token::Close) => {
                            *at += 1;
                            return;
                        }
                        Some(Token::Comma) => *at += 1,
                        None => return,
                        _ => {
                            let before = *at;
                            use_tree(toks, at, path.clone(), out);
                            if *at == before {
                                *at += 1;
                            }
                        }
                    }
                }
            }
            _ => break,
        }
    }
    let mut name = path.last().cloned();
    if let (Some(Token::Ident(word)), Some(Token::Ident(alias))) =
        (toks.get(*at).map(|t| &t.0), toks.get(*at + 1).map(|t| &t.0))
        && word == "as"
    {
        name = Some(alias.clone());
        *at += 2;
    }
    if path.last().is_some_and(|last| last == "self") {
        path.pop();
        name = path.last().cloned();
    }
    if name.as_deref() != Some("_") && !path.is_empty() {
        out.push(Import { path, name, line });
    }
}

impl Graph {
    /// Read every `.rs` file under `src` (a library's root folder, `lib.rs` its root).
    pub fn read(src: &Path, files: Vec<PathBuf>) -> Graph {
        let files: Vec<PathBuf> = files
            .into_iter()
            .filter(|f| f.file_name().is_some_and(|n| n != "main.rs"))
            .collect();
        let mut scopes: HashMap<Vec<String>, Scope> = HashMap::new();
        for (index, file) in files.iter().enumerate() {
            let text = std::fs::read_to_string(file).unwrap();
            let toks = tokens(&text);
            let base = module_path(src, file);
            // The inline module stack: (path, brace depth inside it).
            let mut stack: Vec<(Vec<String>, usize)> = vec![(base.clone(), 0)];
            let mut depth = 0;
            let mut i = 0;
            let scope_of = |scopes: &mut HashMap<Vec<String>, Scope>, path: &Vec<String>| {
                let scope = scopes.entry(path.clone()).or_default();
                scope.file = index;
            };
            scope_of(&mut scopes, &base);
            while i < toks.len() {
                let current = stack.last().unwrap().0.clone();
                let ident = |k: usize| match toks.get(k).map(|t| &t.0) {
                    Some(Token::Ident(s)) => Some(s.as_str()),
                    _ => None,
                };
                match &toks[i].0 {
                    Token::Open => {
                        depth += 1;
                        i += 1;
                    }
                    Token::Close => {
                        if stack.len() > 1 && stack.last().unwrap().1 == depth {
                            stack.pop();
                        }
                        depth -= 1;
                        i += 1;
                    }
                    Token::Ident(word) if word == "use" => {
                        i += 1;
                        let mut imports = Vec::new();
                        use_tree(&toks, &mut i, Vec::new(), &mut imports);
                        scopes.get_mut(&current).unwrap().imports.extend(imports);
                    }
                    Token::Ident(word) if word == "mod" && ident(i + 1).is_some() => {
                        let name = ident(i + 1).unwrap().to_string();
                        if toks.get(i + 2).map(|t| &t.0) == Some(&Token::Open) {
                            let mut inner = current.clone();
                            inner.push(name);
                            scope_of(&mut scopes, &inner);
                            depth += 1;
                            stack.push((inner, depth));
                            i += 3;
                        } else {
                            i += 2;
                        }
                    }
                    Token::Ident(word)
                        if (ITEM_KEYWORDS.contains(&word.as_str()) || word == "macro_rules")
                            && ident(i + 1).is_some_and(|n| !ITEM_KEYWORDS.contains(&n)) =>
                    {
                        let name = ident(i + 1).unwrap().to_string();
                        scopes.get_mut(&current).unwrap().items.insert(name);
                        i += 2;
                    }
                    Token::Ident(first) => {
                        let preceded = i > 0 && toks[i - 1].0 == Token::PathSep;
                        let mut segments = vec![first.clone()];
                        let mut j = i;
                        while toks.get(j + 1).map(|t| &t.0) == Some(&Token::PathSep) {
                            match ident(j + 2) {
                                Some(next) => {
                                    segments.push(next.to_string());
                                    j += 2;
                                }
                                None => break,
                            }
                        }
                        let scope = scopes.get_mut(&current).unwrap();
                        scope.names.entry(first.clone()).or_insert(toks[i].1);
                        if segments.len() > 1 && !preceded {
                            scope.paths.push((segments, toks[i].1));
                        }
                        i = j + 1;
                    }
                    _ => i += 1,
                }
            }
        }
        let mut graph = Graph {
            files,
            scopes,
            edges: BTreeMap::new(),
        };
        graph.edges = graph.find_edges();
        graph
    }

    fn is_module(&self, path: &[String]) -> bool {
        self.scopes.contains_key(path)
    }

    /// Where `segments`, named in module `from`, lead: `Ok(file)` for an item, `Err(module)`
    /// for a module, `None` outside this crate.
    fn resolve(
        &self,
        from: &[String],
        segments: &[String],
        hops: usize,
        globs: bool,
    ) -> Option<Result<usize, Vec<String>>> {
        if hops > 24 || segments.is_empty() {
            return None;
        }
        let mut module: Vec<String> = from.to_vec();
        let mut rest = segments;
        match rest[0].as_str() {
            "crate" => {
                module.clear();
                rest = &rest[1..];
            }
            "self" => rest = &rest[1..],
            "super" => {
                while rest.first().is_some_and(|s| s == "super") {
                    module.pop();
                    rest = &rest[1..];
                }
            }
            _ => {}
        }
        self.resolve_in(module, rest, hops, globs)
    }

    fn resolve_in(
        &self,
        module: Vec<String>,
        segments: &[String],
        hops: usize,
        globs: bool,
    ) -> Option<Result<usize, Vec<String>>> {
        let Some(first) = segments.first() else {
            return Some(Err(module));
        };
        let scope = self.scopes.get(&module)?;
        let mut child = module.clone();
        child.push(first.clone());
        if self.is_module(&child) {
            return self.resolve_in(child, &segments[1..], hops + 1, globs);
        }
        if scope.items.contains(first) {
            return Some(Ok(scope.file));
        }
        for import in scope
            .imports
            .iter()
            .filter(|i| i.name.as_ref() == Some(first))
        {
            match self.resolve(&module, &import.path, hops + 1, globs) {
                Some(Err(target)) => {
                    return self.resolve_in(target, &segments[1..], hops + 1, globs);
                }
                Some(Ok(file)) => return Some(Ok(file)),
                None => {}
            }
        }
        // A glob's own path is resolved without globs, as a path through globs into globs
        // would search forever.
        for import in scope.imports.iter().filter(|i| globs && i.name.is_none()) {
            if let Some(Err(target)) = self.resolve(&module, &import.path, hops + 1, false)
                && target != module
                && let Some(found) = self.resolve_in(target, segments, hops + 1, true)
            {
                return Some(found);
            }
        }
        None
    }

    fn find_edges(&self) -> Edges {
        let mut edges = Edges::new();
        let mut add = |from: usize, to: usize, line: usize| {
            if from != to {
                let seen = edges.entry((from, to)).or_insert(line);
                *seen = (*seen).min(line);
            }
        };
        for (module, scope) in &self.scopes {
            for (segments, line) in &scope.paths {
                if let Some(Ok(file)) = self.resolve(module, segments, 0, true) {
                    add(scope.file, file, *line);
                }
            }
            for import in &scope.imports {
                match &import.name {
                    Some(name) => {
                        if scope.names.contains_key(name)
                            && let Some(Ok(file)) = self.resolve(module, &import.path, 0, true)
                        {
                            add(scope.file, file, import.line);
                        }
                    }
                    None => {
                        let Some(Err(target)) = self.resolve(module, &import.path, 0, false) else {
                            continue;
                        };
                        for name in scope.names.keys() {
                            if let Some(Ok(file)) =
                                self.resolve_in(target.clone(), std::slice::from_ref(name), 0, true)
                            {
                                add(scope.file, file, import.line);
                            }
                        }
                    }
                }
            }
        }
        edges
    }

    /// Every set of two or more files that need each other round a circle (Tarjan's strongly
    /// connected components), each as its files and the edges among them.
    pub fn circles(&self) -> Vec<Vec<(usize, usize, usize)>> {
        let n = self.files.len();
        let mut next: Vec<Vec<usize>> = vec![Vec::new(); n];
        for &(from, to) in self.edges.keys() {
            next[from].push(to);
        }
        let mut index = vec![usize::MAX; n];
        let mut low = vec![0; n];
        let mut on_stack = vec![false; n];
        let mut stack = Vec::new();
        let mut counter = 0;
        let mut components = Vec::new();
        fn visit(
            v: usize,
            next: &[Vec<usize>],
            state: (
                &mut Vec<usize>,
                &mut Vec<usize>,
                &mut Vec<bool>,
                &mut Vec<usize>,
                &mut usize,
            ),
            components: &mut Vec<Vec<usize>>,
        ) {
            let (index, low, on_stack, stack, counter) = state;
            index[v] = *counter;
            low[v] = *counter;
            *counter += 1;
            stack.push(v);
            on_stack[v] = true;
            for &w in &next[v] {
                if index[w] == usize::MAX {
                    visit(w, next, (index, low, on_stack, stack, counter), components);
                    low[v] = low[v].min(low[w]);
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
            }
            if low[v] == index[v] {
                let mut component = Vec::new();
                while let Some(w) = stack.pop() {
                    on_stack[w] = false;
                    component.push(w);
                    if w == v {
                        break;
                    }
                }
                if component.len() > 1 {
                    components.push(component);
                }
            }
        }
        for v in 0..n {
            if index[v] == usize::MAX {
                visit(
                    v,
                    &next,
                    (
                        &mut index,
                        &mut low,
                        &mut on_stack,
                        &mut stack,
                        &mut counter,
                    ),
                    &mut components,
                );
            }
        }
        components
            .into_iter()
            .map(|component| {
                self.edges
                    .iter()
                    .filter(|((from, to), _)| component.contains(from) && component.contains(to))
                    .map(|(&(from, to), &line)| (from, to, line))
                    .collect()
            })
            .collect()
    }

    /// A circle as text: `a.rs:12 needs b.rs`, one edge a line.
    pub fn describe(&self, circle: &[(usize, usize, usize)], src: &Path) -> String {
        let name = |f: usize| {
            self.files[f]
                .strip_prefix(src)
                .unwrap_or(&self.files[f])
                .display()
                .to_string()
        };
        circle
            .iter()
            .map(|&(from, to, line)| format!("  {}:{line} needs {}", name(from), name(to)))
            .collect::<Vec<_>>()
            .join("\n")
    }
}
