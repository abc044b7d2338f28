//! The module graph: the layering of docs/architecture.md holds in the code, no module
//! depends on one of a higher layer, the modules inside each layer form no cycle, and the
//! graph printed in docs/architecture.md is the one the code has.
//! `BUBBLEMESH_BLESS=1 cargo test --test architecture` rewrites that graph.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The layers, lowest first: a module may use its own layer (without cycles) and those below.
/// `error` is the errors every layer names.
const LAYERS: [&[&str]; 6] = [
    &["error", "geom"],
    &["model"],
    &["io", "metric"],
    &["mesh"],
    &["export"],
    &["batch", "info"],
];

const BEGIN: &str = "<!-- module graph: written by tests/architecture.rs -->";
const END: &str = "<!-- end of module graph -->";

fn layer(top: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&top))
}

/// `src/mesh/faces.rs` -> ["mesh", "faces"]; `src/mesh/mod.rs` -> ["mesh"].
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir).unwrap().flatten().collect();
    entries.sort_by_key(|e| e.path());
    for e in entries {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file without its unit tests and comments.
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]\nmod tests").next().unwrap();
    text.lines()
        .map(|l| l.split("//").next().unwrap())
        .collect::<Vec<_>>()
        .join("\n")
}

/// The modules (as paths) that `text`, in module `me`, names: `crate::a::b`, `super::b`,
/// the items of `use super::{a, b}` / `use crate::a::{b, c}` groups, and `use super::*`.
fn references(me: &[String], text: &str, known: &BTreeSet<Vec<String>>) -> BTreeSet<Vec<String>> {
    let mut out = BTreeSet::new();
    let bytes = text.as_bytes();
    let is_ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    for start in ["crate::", "super::"] {
        let mut from = 0;
        while let Some(i) = text[from..].find(start) {
            let at = from + i;
            from = at + start.len();
            if at > 0 && (is_ident(bytes[at - 1]) || bytes[at - 1] == b':') {
                continue;
            }
            // The path after the prefix, up to the first character that is not part of it.
            let rest: String = text[from..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            let base: Vec<String> = if start == "crate::" {
                vec![]
            } else {
                me[..me.len().saturating_sub(1)].to_vec()
            };
            let mut path = base.clone();
            let mut longest = None;
            for seg in rest.split("::").filter(|s| !s.is_empty()) {
                path.push(seg.to_string());
                if known.contains(&path) {
                    longest = Some(path.clone());
                }
            }
            // `use super::{a, b}`: each name in the group.
            let after = &text[from + rest.len()..];
            if (rest.is_empty() || rest.ends_with("::")) && after.starts_with('{') {
                let group = &after[1..after.find('}').unwrap_or(after.len())];
                let prefix: Vec<String> = base
                    .iter()
                    .cloned()
                    .chain(rest.split("::").filter(|s| !s.is_empty()).map(String::from))
                    .collect();
                for name in group.split(',') {
                    let name = name.trim().split("::").next().unwrap_or("").trim();
                    let mut p = prefix.clone();
                    p.push(name.to_string());
                    if known.contains(&p) {
                        out.insert(p);
                    } else if known.contains(&prefix) {
                        // An item of the module the group is in.
                        out.insert(prefix.clone());
                    }
                }
            }
            // `use super::*`: the parent module itself.
            if rest.is_empty() && after.starts_with('*') && known.contains(&base) {
                out.insert(base.clone());
            }
            if let Some(p) = longest {
                out.insert(p);
            }
        }
    }
    out.remove(me);
    out
}

/// Edges between modules of the library, at the level the graph is drawn: top-level modules,
/// and inside `mesh`, `io`, `geom`, `metric`, `model` and `export` their submodules.
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let files: Vec<(Vec<String>, PathBuf)> = files
        .into_iter()
        .map(|f| (module_path(&src, &f), f))
        .filter(|(m, _)| !m.is_empty() && !["lib", "main", "cli"].contains(&m[0].as_str()))
        .collect();
    let known: BTreeSet<Vec<String>> = files.iter().map(|(m, _)| m.clone()).collect();
    let node = |m: &[String]| -> String { m[..m.len().min(2)].join("::") };
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (m, f) in &files {
        let text = code(&std::fs::read_to_string(f).unwrap());
        let from = node(m);
        g.entry(from.clone()).or_default();
        for r in references(m, &text, &known) {
            let to = node(&r);
            // Within one top-level module the edge is between submodules; across, between
            // the top-level modules.
            let (a, b) = if m[0] == r[0] {
                (from.clone(), to)
            } else {
                (m[0].clone(), r[0].clone())
            };
            if a != b {
                g.entry(a).or_default().insert(b);
            }
        }
    }
    g
}

fn top(n: &str) -> &str {
    n.split("::").next().unwrap()
}

/// The text block of docs/architecture.md.
fn render(g: &BTreeMap<String, BTreeSet<String>>) -> String {
    let mut s = String::from("```text\n");
    for (i, layer) in LAYERS.iter().enumerate().rev() {
        s.push_str(&format!("layer {i}: {}\n", layer.join(", ")));
        for m in layer.iter() {
            for (from, to) in g.iter().filter(|(f, _)| top(f) == *m) {
                if !to.is_empty() {
                    let to: Vec<&str> = to.iter().map(String::as_str).collect();
                    s.push_str(&format!("  {from} -> {}\n", to.join(", ")));
                }
            }
        }
    }
    s.push_str("```\n");
    s
}

/// Layering and acyclicity of the library's modules.
#[test]
fn modules_depend_only_downwards_and_without_cycles() {
    let g = graph();
    let mut wrong = Vec::new();
    for (from, to) in &g {
        for t in to {
            let (lf, lt) = (layer(top(from)), layer(top(t)));
            match (lf, lt) {
                (Some(a), Some(b)) if b > a => wrong.push(format!("{from} -> {t} goes up")),
                (None, _) | (_, None) => {
                    wrong.push(format!("{from} -> {t}: a module no layer names"))
                }
                _ => {}
            }
        }
    }
    // No cycle anywhere in the drawn graph (depth-first search for a back edge).
    fn visit<'a>(
        n: &'a str,
        g: &'a BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<&'a str, u8>,
        stack: &mut Vec<&'a str>,
        cycles: &mut Vec<String>,
    ) {
        state.insert(n, 1);
        stack.push(n);
        for t in g.get(n).into_iter().flatten() {
            match state.get(t.as_str()) {
                Some(1) => {
                    let at = stack.iter().position(|s| s == t).unwrap();
                    cycles.push(format!("cycle: {} -> {t}", stack[at..].join(" -> ")));
                }
                Some(_) => {}
                None => visit(t, g, state, stack, cycles),
            }
        }
        stack.pop();
        state.insert(n, 2);
    }
    let mut state = BTreeMap::new();
    for n in g.keys() {
        if !state.contains_key(n.as_str()) {
            visit(n, &g, &mut state, &mut Vec::new(), &mut wrong);
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// docs/architecture.md shows the graph the code has.
#[test]
fn documented_module_graph_is_current() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/architecture.md");
    let doc = std::fs::read_to_string(&path).unwrap();
    let (Some(a), Some(b)) = (doc.find(BEGIN), doc.find(END)) else {
        panic!("docs/architecture.md lacks the markers {BEGIN:?} and {END:?}");
    };
    let current = &doc[a + BEGIN.len() + 1..b];
    let want = render(&graph());
    if current != want {
        if std::env::var_os("BUBBLEMESH_BLESS").is_some() {
            let new = format!("{}{BEGIN}\n{want}{}", &doc[..a], &doc[b..]);
            std::fs::write(&path, new).unwrap();
        } else {
            panic!(
                "the module graph in docs/architecture.md is out of date; run \
                 `BUBBLEMESH_BLESS=1 cargo test --test architecture`.\nIt should read:\n{want}"
            );
        }
    }
}

/// The reference finder on a tiny hand-made case: `super::` in a submodule, a `use` group,
/// and a path naming an item inside a module (the module is what counts).
#[test]
fn references_resolve_super_groups_and_items() {
    let known: BTreeSet<Vec<String>> = [
        vec!["mesh".to_string()],
        vec!["mesh".into(), "faces".into()],
        vec!["mesh".into(), "edges".into()],
        vec!["mesh".into(), "bubble".into()],
        vec!["metric".into()],
    ]
    .into_iter()
    .collect();
    let me = vec!["mesh".to_string(), "faces".to_string()];
    let text = "use super::{bubble::force, edges};\nlet m = crate::metric::FaceMetric::new();";
    let r = references(&me, text, &known);
    let names: Vec<String> = r.iter().map(|p| p.join("::")).collect();
    assert_eq!(names, ["mesh::bubble", "mesh::edges", "metric"]);
    // An item of the parent (not a module) names the parent.
    let r = references(&me, "use super::{FaceStatus, edges};", &known);
    let names: Vec<String> = r.iter().map(|p| p.join("::")).collect();
    assert_eq!(names, ["mesh", "mesh::edges"]);
}
