//! The workspace's own Rust sources as code (comments, string and char literals blanked,
//! `#[cfg(test)]` items left out), for the checks of docs/architecture.md that read the code
//! rather than `cargo metadata`: no `Result<_, String>` and no import circle between the files of
//! a crate (issue 24 item 4).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Where the workspace's crates are (tests/ is the test crate itself: its helpers may use text
/// errors).
pub const ROOTS: [&str; 4] = ["libs", "nodes", "msgs", "tools"];

/// One production source file: its path and its code.
pub struct Source {
    pub path: PathBuf,
    pub code: String,
}

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Every `.rs` file under `dir`, without `tests/`, `benches/` and `target/` folders.
fn rs_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if p.is_dir() {
            if !matches!(name, "tests" | "benches" | "target") {
                rs_files(&p, out);
            }
        } else if name.ends_with(".rs") {
            out.push(p);
        }
    }
}

/// The production sources under `ROOTS`: test modules (`#[cfg(test)] mod x;` files and
/// `#[cfg(test)]` items) are left out.
pub fn production() -> Vec<Source> {
    let root = workspace();
    let mut files = Vec::new();
    for r in ROOTS {
        rs_files(&root.join(r), &mut files);
    }
    let mut test_files = BTreeSet::new();
    let mut out = Vec::new();
    for path in &files {
        let text =
            std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let (code, test_modules) = without_test_items(&code_only(&text));
        let dir = module_dir(path);
        for m in test_modules {
            test_files.insert(dir.join(format!("{m}.rs")));
            test_files.insert(dir.join(&m).join("mod.rs"));
        }
        out.push(Source {
            path: path.clone(),
            code,
        });
    }
    out.retain(|s| !test_files.contains(&s.path));
    out
}

/// The folder a file's child modules are in (`src/` for `lib.rs`, `src/a/` for `src/a.rs`).
fn module_dir(path: &Path) -> PathBuf {
    let parent = path.parent().unwrap_or(Path::new("")).to_path_buf();
    match path.file_stem().and_then(|s| s.to_str()) {
        Some("lib" | "main" | "mod") | None => parent,
        Some(stem) => parent.join(stem),
    }
}

/// `text` with comments and the insides of string and char literals replaced by spaces (line
/// breaks kept, so positions and line numbers stay).
pub fn code_only(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let blank = |ch: char| if ch == '\n' { '\n' } else { ' ' };
    let mut i = 0;
    while i < c.len() {
        let next = c.get(i + 1).copied();
        if c[i] == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c[i] == '/' && next == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(c[i]));
                    i += 1;
                }
            }
        } else if c[i] == 'r'
            && (next == Some('"') || next == Some('#'))
            && (i == 0 || !is_ident(c[i - 1]))
        {
            // raw string r"…" / r#"…"#
            let mut j = i + 1;
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) != Some(&'"') {
                out.push(c[i]);
                i += 1;
                continue;
            }
            out.push('"');
            i = j + 1;
            while i < c.len() {
                if c[i] == '"' && (0..hashes).all(|k| c.get(i + 1 + k) == Some(&'#')) {
                    out.push('"');
                    i += 1 + hashes;
                    break;
                }
                out.push(blank(c[i]));
                i += 1;
            }
        } else if c[i] == '"' {
            out.push('"');
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < c.len() {
                    out.push(blank(c[i]));
                    i += 1;
                }
            }
            out.push('"');
            i += 1;
        } else if c[i] == '\'' {
            // a char literal ('x', '\n', '\u{7f}'), not a lifetime ('a)
            let end = if next == Some('\\') {
                (i + 3..c.len().min(i + 12)).find(|&j| c[j] == '\'')
            } else if c.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(e) => {
                    out.push('\'');
                    out.extend(std::iter::repeat_n(' ', e - i - 1));
                    out.push('\'');
                    i = e + 1;
                }
                None => {
                    out.push('\'');
                    i += 1;
                }
            }
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

fn is_ident(ch: char) -> bool {
    ch.is_alphanumeric() || ch == '_'
}

/// `code` (comments and literals blanked) with every `#[cfg(test)]` item blanked, up to its `;`
/// or the brace that closes it; and the names of the `#[cfg(test)] mod name;` files.
pub fn without_test_items(code: &str) -> (String, Vec<String>) {
    let mut c: Vec<char> = code.chars().collect();
    let mut files = Vec::new();
    let marker: Vec<char> = "#[cfg(test)]".chars().collect();
    let mut i = 0;
    while i + marker.len() <= c.len() {
        if c[i..i + marker.len()] != marker[..] {
            i += 1;
            continue;
        }
        let start = i;
        let mut j = i + marker.len();
        let mut depth = 0usize;
        let mut end = c.len();
        let mut item = String::new();
        while j < c.len() {
            match c[j] {
                '{' => depth += 1,
                '}' => {
                    depth = depth.saturating_sub(1);
                    if depth == 0 {
                        end = j + 1;
                        break;
                    }
                }
                ';' if depth == 0 => {
                    end = j + 1;
                    break;
                }
                _ => {}
            }
            if depth == 0 {
                item.push(c[j]);
            }
            j += 1;
        }
        if item.trim_end().ends_with(';') || c.get(end - 1) == Some(&';') {
            let words: Vec<&str> = item.trim_end_matches(';').split_whitespace().collect();
            if let Some(k) = words.iter().position(|w| *w == "mod") {
                if let Some(name) = words.get(k + 1) {
                    files.push(name.trim_end_matches(';').to_string());
                }
            }
        }
        for ch in &mut c[start..end] {
            if *ch != '\n' {
                *ch = ' ';
            }
        }
        i = end;
    }
    (c.into_iter().collect(), files)
}

/// Every `Result<…, String>` in `code`: (line, the type as written).
pub fn string_results(code: &str) -> Vec<(usize, String)> {
    let c: Vec<char> = code.chars().collect();
    let word: Vec<char> = "Result<".chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i + word.len() <= c.len() {
        if c[i..i + word.len()] != word[..] || (i > 0 && is_ident(c[i - 1])) {
            i += 1;
            continue;
        }
        let mut j = i + word.len();
        let mut depth = 1;
        let mut args = vec![String::new()];
        while j < c.len() {
            let ch = c[j];
            match ch {
                '<' | '(' | '[' => depth += 1,
                '>' if j > 0 && c[j - 1] == '-' => {}
                '>' | ')' | ']' => {
                    depth -= 1;
                    if depth == 0 {
                        break;
                    }
                }
                _ => {}
            }
            if ch == ',' && depth == 1 {
                args.push(String::new());
            } else if let Some(last) = args.last_mut() {
                last.push(ch);
            }
            j += 1;
        }
        let error = args.last().map(|a| a.trim()).unwrap_or("");
        if args.len() >= 2
            && matches!(
                error,
                "String" | "std::string::String" | "alloc::string::String"
            )
        {
            let line = c[..i].iter().filter(|&&ch| ch == '\n').count() + 1;
            let text: String = c[i..(j + 1).min(c.len())].iter().collect();
            out.push((line, text.split_whitespace().collect::<Vec<_>>().join(" ")));
        }
        i = j.max(i + 1);
    }
    out
}

/// A module path inside its crate (`["runner", "local"]`; the crate root is `[]`).
pub type ModulePath = Vec<String>;

/// The crates' module graphs: for each crate's `src/`, the modules each module names by a
/// `crate::…` or `super::…` path (the root and a module's own ancestors and descendants left out:
/// a parent declares its children, a child may use its parent's items).
pub fn module_edges(sources: &[Source]) -> BTreeMap<PathBuf, BTreeSet<(ModulePath, ModulePath)>> {
    let mut crates: BTreeMap<PathBuf, BTreeMap<ModulePath, &Source>> = BTreeMap::new();
    for s in sources {
        let Some((src, module)) = module_of(&s.path) else {
            continue;
        };
        crates.entry(src).or_default().insert(module, s);
    }
    let mut out = BTreeMap::new();
    for (src, modules) in &crates {
        let mut edges = BTreeSet::new();
        for (module, s) in modules {
            for target in named_modules(&s.code, module, modules) {
                let related = target.starts_with(module) || module.starts_with(&target);
                if !target.is_empty() && !related {
                    edges.insert((module.clone(), target));
                }
            }
        }
        out.insert(src.clone(), edges);
    }
    out
}

/// The crate folder's `src/` and the module path of a file in it (binaries under `src/bin/` and
/// examples are crates of their own: left out).
fn module_of(path: &Path) -> Option<(PathBuf, ModulePath)> {
    let parts: Vec<String> = path
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    let at = parts.iter().rposition(|p| p == "src")?;
    let rest = &parts[at + 1..];
    if rest.first().map(String::as_str) == Some("bin") {
        return None;
    }
    let mut module: Vec<String> = rest
        .iter()
        .map(|p| p.trim_end_matches(".rs").to_string())
        .collect();
    if matches!(
        module.last().map(String::as_str),
        Some("lib" | "main" | "mod")
    ) {
        module.pop();
    }
    if rest.len() == 1 && rest[0] == "main.rs" && parts.iter().any(|p| p == "lib.rs") {
        return None;
    }
    Some((parts[..=at].iter().collect(), module))
}

/// The modules of `modules` that `code` (the file of `module`) names by `crate::` or `super::`
/// paths, `use` groups (`crate::{a::X, b::{self, Y}}`) included.
fn named_modules(
    code: &str,
    module: &ModulePath,
    modules: &BTreeMap<ModulePath, &Source>,
) -> BTreeSet<ModulePath> {
    let mut out = BTreeSet::new();
    let c: Vec<char> = code.chars().collect();
    let mut i = 0;
    while i < c.len() {
        let starts = ["crate::", "super::"].iter().any(|w| {
            let w: Vec<char> = w.chars().collect();
            c.get(i..i + w.len()) == Some(&w[..])
        });
        if !starts || (i > 0 && (is_ident(c[i - 1]) || c[i - 1] == ':')) {
            i += 1;
            continue;
        }
        let mut j = i;
        for segs in use_tree(&c, &mut j) {
            let mut base: ModulePath = if segs.first().map(String::as_str) == Some("crate") {
                Vec::new()
            } else {
                module.clone()
            };
            let mut rest: Vec<&str> = segs
                .iter()
                .map(String::as_str)
                .skip_while(|s| *s == "crate")
                .collect();
            while rest.first() == Some(&"super") {
                base.pop();
                rest.remove(0);
            }
            rest.retain(|s| *s != "self");
            for k in (1..=rest.len()).rev() {
                let mut candidate = base.clone();
                candidate.extend(rest[..k].iter().map(|s| s.to_string()));
                if modules.contains_key(&candidate) {
                    out.insert(candidate);
                    break;
                }
            }
        }
        i = j.max(i + 1);
    }
    out
}

/// The paths of one path or `use` tree starting at `c[*j]`, each as its segments; `*j` ends after it.
fn use_tree(c: &[char], j: &mut usize) -> Vec<Vec<String>> {
    let skip_ws = |j: &mut usize| {
        while *j < c.len() && c[*j].is_whitespace() {
            *j += 1;
        }
    };
    let mut segs = Vec::new();
    loop {
        skip_ws(j);
        if c.get(*j) == Some(&'{') {
            *j += 1;
            let mut out = Vec::new();
            loop {
                for sub in use_tree(c, j) {
                    out.push(segs.iter().cloned().chain(sub).collect());
                }
                skip_ws(j);
                match c.get(*j) {
                    Some(',') => *j += 1,
                    Some('}') => {
                        *j += 1;
                        break;
                    }
                    _ => break,
                }
                skip_ws(j);
                if c.get(*j) == Some(&'}') {
                    *j += 1;
                    break;
                }
            }
            return out;
        }
        let start = *j;
        while *j < c.len() && (is_ident(c[*j]) || c[*j] == '*') {
            *j += 1;
        }
        if *j == start {
            return vec![segs];
        }
        segs.push(c[start..*j].iter().collect());
        if c.get(*j) == Some(&':') && c.get(*j + 1) == Some(&':') {
            *j += 2;
        } else {
            return vec![segs];
        }
    }
}

/// The circles of a module graph: each strongly connected set of more than one module, sorted.
pub fn circles(edges: &BTreeSet<(ModulePath, ModulePath)>) -> Vec<Vec<ModulePath>> {
    let nodes: BTreeSet<&ModulePath> = edges.iter().flat_map(|(a, b)| [a, b]).collect();
    let reach = |from: &ModulePath| {
        let mut seen: BTreeSet<&ModulePath> = BTreeSet::new();
        let mut todo = vec![from];
        while let Some(n) = todo.pop() {
            for (a, b) in edges {
                if a == n && seen.insert(b) {
                    todo.push(b);
                }
            }
        }
        seen
    };
    let reaches: BTreeMap<&ModulePath, BTreeSet<&ModulePath>> =
        nodes.iter().map(|n| (*n, reach(n))).collect();
    let mut out: Vec<Vec<ModulePath>> = Vec::new();
    for n in &nodes {
        if !reaches[n].contains(n) {
            continue;
        }
        let mut set: Vec<ModulePath> = nodes
            .iter()
            .filter(|m| reaches[n].contains(*m) && reaches[*m].contains(*n))
            .map(|m| (*m).clone())
            .collect();
        set.sort();
        if !out.contains(&set) {
            out.push(set);
        }
    }
    out
}
