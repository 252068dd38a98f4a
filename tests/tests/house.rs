//! The house rules a newcomer leans on, checked on the tree itself: no source file imports one
//! that imports it back (crates cannot form circles; modules inside a crate can, and the task's
//! once did), and every repository path the docs name exists.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The workspace's member crates (`members` in the root `Cargo.toml`).
fn members() -> Vec<String> {
    let text = std::fs::read_to_string(root().join("Cargo.toml")).expect("Cargo.toml");
    let line = text.lines().find(|l| l.trim_start().starts_with("members")).expect("a members line");
    line.split('"').skip(1).step_by(2).map(str::to_owned).collect()
}

/// Every file under `dir` whose extension is `ext`, recursively.
fn files_with(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files_with(&p, ext, out);
        } else if p.extension().is_some_and(|x| x == ext) {
            out.push(p);
        }
    }
}

/// A library file's module path inside its crate (`dribble/terms/mod.rs` → `dribble::terms`,
/// `lib.rs` → ``); `None` for binaries and test-only files.
fn module_of(rel: &Path) -> Option<String> {
    let parts: Vec<String> = rel.iter().map(|c| c.to_string_lossy().into_owned()).collect();
    if parts.first().is_some_and(|p| p == "bin") || parts.last().is_some_and(|p| p == "main.rs" || p == "tests.rs") {
        return None;
    }
    let mut segs: Vec<String> = parts.iter().map(|p| p.trim_end_matches(".rs").to_owned()).collect();
    if segs.last().is_some_and(|s| s == "mod" || s == "lib") {
        segs.pop();
    }
    Some(segs.join("::"))
}

/// The code of a file without its comments and without its `#[cfg(test)] mod tests` (by house
/// style the last item), so that docs and tests do not count as imports.
fn code_of(text: &str) -> String {
    let cut = text.find("#[cfg(test)]\nmod tests").unwrap_or(text.len());
    text[..cut].lines().filter(|l| !l.trim_start().starts_with("//")).collect::<Vec<_>>().join("\n")
}

/// The `a::b::c` paths after each `anchor` (`crate::`, `super::`) in `code`, a brace group
/// (`crate::{a::b, c}`) giving one path per member.
fn paths_after(code: &str, anchor: &str) -> Vec<Vec<String>> {
    let ident = |s: &str| s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect::<String>();
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(k) = rest.find(anchor) {
        let before = rest[..k].chars().last();
        rest = &rest[k + anchor.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        let group: Vec<&str> = if let Some(inner) = rest.strip_prefix('{') {
            let end = inner.find('}').unwrap_or(inner.len());
            inner[..end].split(',').collect()
        } else {
            vec![rest]
        };
        for member in group {
            let mut segs = Vec::new();
            let mut m = member.trim_start();
            loop {
                let id = ident(m);
                if id.is_empty() {
                    break;
                }
                m = &m[id.len()..];
                segs.push(id);
                match m.strip_prefix("::") {
                    Some(r) => m = r,
                    None => break,
                }
            }
            if !segs.is_empty() {
                out.push(segs);
            }
        }
    }
    out
}

/// The longest prefix of `segs` (after `base`) that is a module of the crate.
fn resolve(base: &[String], segs: &[String], modules: &BTreeSet<String>, reexports: &BTreeMap<String, String>) -> Option<String> {
    let mut best = None;
    for n in 1..=segs.len() {
        let cand: Vec<String> = base.iter().chain(&segs[..n]).cloned().collect();
        let name = cand.join("::");
        if modules.contains(&name) {
            best = Some(name);
        }
    }
    if best.is_none() && base.is_empty() {
        // `crate::TransportError`: a re-export at the crate root names its module.
        best = reexports.get(&segs[0]).cloned();
    }
    best
}

/// Each library file's module and the modules of the crate it imports.
fn import_graph(krate: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let src = krate.join("src");
    let mut files = Vec::new();
    files_with(&src, "rs", &mut files);
    let mut code = BTreeMap::new();
    for f in &files {
        if let Some(m) = module_of(f.strip_prefix(&src).expect("under src")) {
            code.insert(m, code_of(&std::fs::read_to_string(f).expect("read")));
        }
    }
    let modules: BTreeSet<String> = code.keys().cloned().collect();
    // `pub use module::{A, B};` at the root.
    let mut reexports = BTreeMap::new();
    if let Some(lib) = code.get("") {
        for line in lib.split(';') {
            let Some(r) = line.trim().strip_prefix("pub use ") else { continue };
            let Some((module, names)) = r.split_once("::") else { continue };
            for n in names.split(|c: char| !(c.is_alphanumeric() || c == '_')).filter(|n| !n.is_empty()) {
                reexports.insert(n.to_owned(), module.to_owned());
            }
        }
    }
    let mut graph = BTreeMap::new();
    for (m, text) in &code {
        let here: Vec<String> = if m.is_empty() { Vec::new() } else { m.split("::").map(str::to_owned).collect() };
        let mut to = BTreeSet::new();
        for segs in paths_after(text, "crate::") {
            to.extend(resolve(&[], &segs, &modules, &reexports));
        }
        // `super::x` from `a::b` (a file `a/b.rs`) is `a::x`.
        let parent = &here[..here.len().saturating_sub(1)];
        for segs in paths_after(text, "super::") {
            to.extend(resolve(parent, &segs, &modules, &reexports).or_else(|| Some(parent.join("::"))));
        }
        to.remove(m);
        // The root only declares and re-exports.
        to.remove("");
        graph.insert(m.clone(), to);
    }
    graph
}

/// The circles of `graph` (its strongly connected components of more than one module).
fn circles(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    // Reachability by search from every node: small graphs, clear code.
    let reach = |from: &String| {
        let mut seen = BTreeSet::new();
        let mut stack = vec![from.clone()];
        while let Some(n) = stack.pop() {
            for m in graph.get(&n).into_iter().flatten() {
                if seen.insert(m.clone()) {
                    stack.push(m.clone());
                }
            }
        }
        seen
    };
    let reaches: BTreeMap<&String, BTreeSet<String>> = graph.keys().map(|k| (k, reach(k))).collect();
    let mut done = BTreeSet::new();
    let mut out = Vec::new();
    for a in graph.keys() {
        if done.contains(a) || !reaches[a].contains(a) {
            continue;
        }
        let comp: Vec<String> = graph.keys().filter(|b| reaches[a].contains(*b) && reaches[*b].contains(a)).cloned().collect();
        done.extend(comp.iter().cloned());
        out.push(comp);
    }
    out
}

#[test]
fn no_source_file_imports_one_that_imports_it_back() {
    let mut found = Vec::new();
    for m in members() {
        for c in circles(&import_graph(&root().join(&m))) {
            found.push(format!("{m}: {}", c.join(" ↔ ")));
        }
    }
    assert!(found.is_empty(), "import circles:\n{}", found.join("\n"));
}

#[test]
fn the_circle_check_finds_a_circle() {
    // Two modules that import each other, one through a brace group, one through `super`.
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("src");
    std::fs::create_dir_all(src.join("a")).expect("mkdir");
    std::fs::write(src.join("lib.rs"), "pub mod a;\npub mod b;\n").expect("write");
    std::fs::write(src.join("a/mod.rs"), "pub mod c;\nuse crate::{b::B, a::c};\npub struct A;\n").expect("write");
    std::fs::write(src.join("a/c.rs"), "// crate::b in a comment is no import\npub struct C;\n").expect("write");
    std::fs::write(src.join("b.rs"), "pub struct B(crate::a::A);\n").expect("write");
    let graph = import_graph(dir.path());
    assert_eq!(circles(&graph), vec![vec!["a".to_owned(), "b".to_owned()]], "{graph:?}");
    std::fs::write(src.join("b.rs"), "pub struct B;\n").expect("write");
    std::fs::write(src.join("a/c.rs"), "use super::A;\npub struct C;\n").expect("write");
    // `a` imports its child `c` and `c` its parent: a circle too.
    assert_eq!(circles(&import_graph(dir.path())), vec![vec!["a".to_owned(), "a::c".to_owned()]]);
}

/// The repository paths a Markdown text names: in backticks or as link targets, from one of
/// the repository's top-level directories, without placeholders; `(path, line)`.
fn named_paths(text: &str) -> Vec<(String, usize)> {
    const ROOTS: [&str; 16] = [
        "core/",
        "task/",
        "sim-worker/",
        "learner/",
        "broker/",
        "deploy/",
        "remote/",
        "tests/",
        "policy/",
        "scripts/",
        "configs/",
        "docs/",
        "models/",
        "assets/",
        ".ci/",
        "vendor/",
    ];
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut cands: Vec<&str> = line.split('`').skip(1).step_by(2).collect();
        cands.extend(line.split("](").skip(1).filter_map(|s| s.split(')').next()));
        for c in cands {
            let c = c.split_whitespace().next().unwrap_or("");
            let c = c.split('#').next().unwrap_or("").split("::").next().unwrap_or("");
            let c = c.trim_end_matches(|ch: char| ".,;:)".contains(ch));
            // `file.rs:120` names a line of the file.
            let c = match c.rsplit_once(':') {
                Some((p, n)) if !n.is_empty() && n.chars().all(|ch| ch.is_ascii_digit() || ch == '-') => p,
                _ => c,
            };
            if ROOTS.iter().any(|r| c.starts_with(r)) && !c.contains(['<', '>', '*', '…', '{', '}', '$', '|']) {
                out.push((c.to_owned(), i + 1));
            }
        }
    }
    out
}

#[test]
fn every_repository_path_the_docs_name_exists() {
    let root = root();
    // The front page, the docs, and every model's README (its eval reports beside it too).
    let mut docs = vec![root.join("README.md")];
    files_with(&root.join("docs"), "md", &mut docs);
    files_with(&root.join("models"), "md", &mut docs);
    let mut missing = Vec::new();
    let mut checked = 0;
    for d in docs.iter().filter(|d| d.is_file()) {
        let text = std::fs::read_to_string(d).expect("read");
        for (p, line) in named_paths(&text) {
            checked += 1;
            if !root.join(&p).exists() {
                missing.push(format!("{}:{line}: {p}", d.strip_prefix(&root).unwrap_or(d).display()));
            }
        }
    }
    println!("{checked} paths named in {} docs", docs.len());
    assert!(checked > 200, "only {checked} paths found: the scan is broken");
    assert!(missing.is_empty(), "paths the docs name that do not exist:\n{}", missing.join("\n"));
}

#[test]
fn the_path_scan_reads_backticks_links_and_line_numbers_and_skips_placeholders() {
    let text = "See `task/src/spec.rs:120`, [the doc](docs/TASK.md#rewards) and `models/<name>/config.toml`.\n\
                Run `scripts/test.sh --help`; `dribble_task::spec` is code, `sim-worker/src/dribble.rs::raw_terms` a file.";
    let got: Vec<String> = named_paths(text).into_iter().map(|(p, _)| p).collect();
    assert_eq!(got, ["task/src/spec.rs", "docs/TASK.md", "scripts/test.sh", "sim-worker/src/dribble.rs"]);
}
