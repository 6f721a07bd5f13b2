//! The floors of docs/architecture.md hold: every workspace crate is in its table, no crate uses
//! one of a higher floor, and no crate marked "DDS: no" reaches rustdds, ros2-client or tokio
//! through its normal dependencies. The table is read from the document, so the map and the check
//! are one thing; `cargo metadata` gives the real dependency graph. Inside the crates (read from
//! the sources, [`sources`]): no `Result<_, String>` outside tests, no import circle between the
//! files of a crate.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

#[path = "architecture/sources.rs"]
mod sources;

const START: &str = "<!-- architecture-floors -->";
const END: &str = "<!-- /architecture-floors -->";
/// The crates that open DDS participants or run the async executor.
const DDS_CRATES: [&str; 3] = ["rustdds", "ros2-client", "tokio"];

#[derive(Debug, Clone, PartialEq)]
struct Floor {
    level: u32,
    dds: bool,
}

/// The table of docs/architecture.md: crate → floor.
fn floors_of(doc: &str) -> Result<BTreeMap<String, Floor>, String> {
    let a = doc.find(START).ok_or(format!("no {START} block"))? + START.len();
    let b = a + doc[a..]
        .find(END)
        .ok_or(format!("no {END} after {START}"))?;
    let mut floors = BTreeMap::new();
    for (n, line) in doc[a..b].lines().enumerate() {
        let cells: Vec<&str> = line
            .trim()
            .trim_matches('|')
            .split('|')
            .map(str::trim)
            .collect();
        if cells.len() < 3
            || cells[0] == "crate"
            || cells[0].starts_with("---")
            || cells[0].is_empty()
        {
            continue;
        }
        let level = cells[1]
            .split_whitespace()
            .next()
            .and_then(|s| s.parse::<u32>().ok())
            .ok_or(format!(
                "table row {n}: floor '{}' does not start with a number",
                cells[1]
            ))?;
        let dds = match cells[2] {
            "yes" => true,
            "no" => false,
            other => {
                return Err(format!(
                    "table row {n}: DDS '{other}' is neither yes nor no"
                ))
            }
        };
        if floors
            .insert(cells[0].to_string(), Floor { level, dds })
            .is_some()
        {
            return Err(format!("table row {n}: crate {} listed twice", cells[0]));
        }
    }
    Ok(floors)
}

struct Graph {
    /// workspace crate names
    members: BTreeSet<String>,
    /// package id → name
    names: BTreeMap<String, String>,
    /// package id → (dependency id, is a normal or build dependency)
    deps: BTreeMap<String, Vec<(String, bool)>>,
}

fn cargo_metadata() -> Graph {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--locked", "--offline"])
        .current_dir(&root)
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: Value = serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON");
    let mut names = BTreeMap::new();
    for p in meta["packages"].as_array().expect("packages") {
        names.insert(
            p["id"].as_str().expect("id").to_string(),
            p["name"].as_str().expect("name").to_string(),
        );
    }
    let members = meta["workspace_members"]
        .as_array()
        .expect("workspace_members")
        .iter()
        .map(|id| names[id.as_str().expect("member id")].clone())
        .collect();
    let mut deps = BTreeMap::new();
    for node in meta["resolve"]["nodes"].as_array().expect("resolve.nodes") {
        let id = node["id"].as_str().expect("node id").to_string();
        let mut edges = Vec::new();
        for d in node["deps"].as_array().expect("deps") {
            let dep_id = d["pkg"].as_str().expect("dep pkg").to_string();
            let kinds = d["dep_kinds"].as_array().expect("dep_kinds");
            let runtime = kinds.iter().any(|k| k["kind"].as_str() != Some("dev"));
            let dev = kinds.iter().any(|k| k["kind"].as_str() == Some("dev"));
            if runtime {
                edges.push((dep_id.clone(), true));
            }
            if dev {
                edges.push((dep_id, false));
            }
        }
        deps.insert(id, edges);
    }
    Graph {
        members,
        names,
        deps,
    }
}

impl Graph {
    fn id_of(&self, name: &str) -> &str {
        self.names
            .iter()
            .find(|(_, n)| n.as_str() == name)
            .map(|(id, _)| id.as_str())
            .expect("a workspace crate is in the resolve graph")
    }

    /// Every package a crate reaches through normal and build dependencies.
    fn runtime_closure(&self, name: &str) -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut todo = vec![self.id_of(name).to_string()];
        while let Some(id) = todo.pop() {
            for (dep, runtime) in self.deps.get(&id).into_iter().flatten() {
                if *runtime && seen.insert(dep.clone()) {
                    todo.push(dep.clone());
                }
            }
        }
        seen.into_iter().map(|id| self.names[&id].clone()).collect()
    }
}

fn document() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/architecture.md");
    std::fs::read_to_string(&path).expect("docs/architecture.md")
}

#[test]
fn every_workspace_crate_has_a_floor_and_every_listed_crate_exists() {
    let floors = floors_of(&document()).expect("the floor table reads");
    let graph = cargo_metadata();
    let listed: BTreeSet<String> = floors.keys().cloned().collect();
    let missing: Vec<_> = graph.members.difference(&listed).collect();
    let stale: Vec<_> = listed.difference(&graph.members).collect();
    assert!(
        missing.is_empty(),
        "crates missing from docs/architecture.md: {missing:?}"
    );
    assert!(
        stale.is_empty(),
        "docs/architecture.md lists crates that are gone: {stale:?}"
    );
}

#[test]
fn no_crate_uses_one_of_a_higher_floor() {
    let floors = floors_of(&document()).expect("the floor table reads");
    let graph = cargo_metadata();
    let mut wrong = Vec::new();
    let mut edges = 0;
    for name in &graph.members {
        let Some(own) = floors.get(name) else {
            continue;
        };
        for (dep, runtime) in &graph.deps[graph.id_of(name)] {
            let dep_name = &graph.names[dep];
            let Some(theirs) = floors.get(dep_name) else {
                continue;
            };
            edges += 1;
            // dev-dependencies may reach up (a unit test may borrow a helper); normal ones may not
            if *runtime && theirs.level > own.level {
                wrong.push(format!(
                    "{name} (floor {}) uses {dep_name} (floor {})",
                    own.level, theirs.level
                ));
            }
        }
    }
    assert!(
        edges > 30,
        "only {edges} workspace edges seen: the metadata was not read"
    );
    assert!(
        wrong.is_empty(),
        "imports that climb a floor:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn crates_without_dds_reach_no_dds_crate() {
    let floors = floors_of(&document()).expect("the floor table reads");
    let graph = cargo_metadata();
    let mut wrong = Vec::new();
    let mut checked = 0;
    for (name, floor) in &floors {
        if floor.dds || !graph.members.contains(name) {
            continue;
        }
        checked += 1;
        let reach = graph.runtime_closure(name);
        for dds in DDS_CRATES {
            if reach.contains(dds) {
                wrong.push(format!("{name} reaches {dds}"));
            }
        }
    }
    assert!(checked >= 10, "only {checked} DDS-free crates checked");
    assert!(
        wrong.is_empty(),
        "crates marked 'DDS: no' that reach DDS:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_dds_crates_are_seen_where_they_are_used() {
    // the check above means something only if the closure does find DDS where it is
    let graph = cargo_metadata();
    let reach = graph.runtime_closure("limbact_ros");
    for dds in ["rustdds", "ros2-client"] {
        assert!(
            reach.contains(dds),
            "limbact_ros should reach {dds}: {reach:?}"
        );
    }
}

#[test]
fn the_table_reader_refuses_what_it_cannot_read() {
    let bad_floor = format!("{START}\n| a | x | no | … |\n{END}");
    assert!(floors_of(&bad_floor).unwrap_err().contains("floor 'x'"));
    let bad_dds = format!("{START}\n| a | 1 model | maybe | … |\n{END}");
    assert!(floors_of(&bad_dds).unwrap_err().contains("DDS 'maybe'"));
    let twice = format!("{START}\n| a | 1 m | no | x |\n| a | 2 m | no | y |\n{END}");
    assert!(floors_of(&twice).unwrap_err().contains("listed twice"));
    let good = format!("{START}\n| crate | floor | DDS | what |\n| --- | --- | --- | --- |\n| a | 2 m | yes | x |\n{END}");
    assert_eq!(
        floors_of(&good).unwrap()["a"],
        Floor {
            level: 2,
            dds: true
        }
    );
}

/// `path` from the workspace root, for messages.
fn shown(path: &Path) -> String {
    let root = sources::workspace();
    path.strip_prefix(&root)
        .unwrap_or(path)
        .display()
        .to_string()
}

#[test]
fn no_result_with_a_string_error_outside_tests() {
    let files = sources::production();
    assert!(
        files.len() > 100,
        "only {} source files read: the roots were not found",
        files.len()
    );
    let found: Vec<String> = files
        .iter()
        .flat_map(|s| {
            sources::string_results(&s.code)
                .into_iter()
                .map(|(line, t)| format!("{}:{line}: {t}", shown(&s.path)))
        })
        .collect();
    assert!(
        found.is_empty(),
        "a typed error (thiserror in a library, anyhow in a binary), not a String:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_source_reader_finds_a_string_error_where_there_is_one() {
    // the check above means something only if the reader sees what it looks for, and only there
    let text = r##"fn a() -> Result<Vec<(String, u8)>, String> { todo!() }
fn b() -> std::io::Result<String> { todo!() }
fn c(f: impl Fn(&str) -> Result<(), String>) -> Result<u8, Error> { f("'}'") }
// fn d() -> Result<(), String>
const E: &str = "Result<(), String> {";
const F: &str = r#"Result<(), String>"#;
const G: char = '{';
fn h<'a>(x: &'a str) -> std::result::Result<&'a str, String> { Ok(x) }
#[cfg(test)]
mod tests {
    fn e() -> Result<(), String> { Ok(()) }
}
#[cfg(test)]
mod more;
fn last() -> Result<(), String> { Ok(()) }
"##;
    let (code, test_files) = sources::without_test_items(&sources::code_only(text));
    let lines: Vec<usize> = sources::string_results(&code)
        .into_iter()
        .map(|(l, _)| l)
        .collect();
    assert_eq!(lines, vec![1, 3, 8, 15], "{code}");
    assert_eq!(test_files, vec!["more".to_string()]);
}

#[test]
fn no_import_circles_between_the_files_of_a_crate() {
    let graphs = sources::module_edges(&sources::production());
    let edges: usize = graphs.values().map(BTreeSet::len).sum();
    assert!(
        edges > 50,
        "only {edges} edges between the files of the crates: the sources were not read"
    );
    let found: Vec<String> = graphs
        .iter()
        .flat_map(|(src, e)| {
            sources::circles(e).into_iter().map(move |c| {
                let c: Vec<String> = c.iter().map(|m| m.join("::")).collect();
                format!("{}: {}", shown(src), c.join(" ↔ "))
            })
        })
        .collect();
    assert!(
        found.is_empty(),
        "files of one crate that import each other (move the shared type to the file that owns it):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_circle_finder_sees_a_circle_through_paths_and_use_groups() {
    let source = |path: &str, code: &str| sources::Source {
        path: PathBuf::from(path),
        code: code.to_string(),
    };
    let files = [
        source(
            "x/src/lib.rs",
            "pub mod a; pub mod b; pub mod c; pub mod d;",
        ),
        source("x/src/a.rs", "use crate::{b::{self, B}, d::D};"),
        source("x/src/b.rs", "fn f() -> crate::c::C { todo!() }"),
        source("x/src/c/mod.rs", "use super::a::A; mod inner;"),
        source("x/src/c/inner.rs", "use super::super::d::D; use super::C;"),
        source("x/src/d.rs", "pub struct D;"),
    ];
    let graphs = sources::module_edges(&files);
    let edges = &graphs[&PathBuf::from("x/src")];
    let m = |s: &str| -> Vec<String> { s.split("::").map(String::from).collect() };
    assert!(edges.contains(&(m("c::inner"), m("d"))), "{edges:?}");
    assert!(
        !edges.contains(&(m("c::inner"), m("c"))),
        "a child may use its parent: {edges:?}"
    );
    assert_eq!(sources::circles(edges), vec![vec![m("a"), m("b"), m("c")]]);
}
