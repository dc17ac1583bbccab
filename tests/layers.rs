//! The layering rules, checked on the source (docs/architecture.md, "Layers"):
//!
//! - a module imports only from its own group of `src/lib.rs` or from groups below it: the
//!   groups and their order are read from `lib.rs` itself (its `// N. ...` comments), so the
//!   tools (the simulator among them) are imported by nothing of the core;
//! - the wire contract and the outputs import nothing of the estimator (`estimator`,
//!   `filter`, `pipeline`): the messages are plain data, `to_wire.rs` makes them;
//! - no two files of the library import each other, directly or round a loop.
//!
//! Unit tests (from a `#[cfg(test)]` line on, and `tests.rs` files) may use anything as a
//! source of test data; the shipped code may not.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The parts that must not import the estimator, and what counts as the estimator.
const BELOW_ESTIMATOR: [&str; 2] = ["contract", "outputs"];
const ESTIMATOR: [&str; 3] = ["estimator", "filter", "pipeline"];

fn rust_files(p: &Path, out: &mut Vec<PathBuf>) {
    if p.is_dir() {
        for e in crate::fixture::sorted_entries(p) {
            rust_files(&e, out);
        }
    } else if p.extension().is_some_and(|x| x == "rs") {
        out.push(p.to_path_buf());
    }
}

/// The shipped part of a file: lines before its first `#[cfg(test)]`, comments cut.
fn shipped(text: &str) -> Vec<(usize, String)> {
    text.lines()
        .enumerate()
        .take_while(|(_, l)| l.trim() != "#[cfg(test)]")
        .map(|(i, l)| (i + 1, l.split("//").next().unwrap_or("").to_string()))
        .collect()
}

fn library_files() -> Vec<PathBuf> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    // The binary (main.rs, cli.rs, commands/) is another crate; tests.rs files are tests.
    files.retain(|f| {
        let rel = f.strip_prefix(&src).unwrap();
        !(rel.starts_with("commands")
            || rel == Path::new("main.rs")
            || rel == Path::new("cli.rs")
            || f.file_name().is_some_and(|n| n == "tests.rs"))
    });
    files
}

#[test]
fn the_contract_and_the_outputs_import_nothing_of_the_estimator() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut found = Vec::new();
    for f in library_files() {
        let rel = f.strip_prefix(&src).unwrap();
        if !BELOW_ESTIMATOR.iter().any(|p| rel.starts_with(p)) {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        for (line, code) in shipped(&text) {
            for target in references(&module_of(rel), &code) {
                if target
                    .first()
                    .is_some_and(|m| ESTIMATOR.contains(&m.as_str()))
                {
                    found.push(format!("{}:{line}: {}", rel.display(), code.trim()));
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "imports of the estimator:\n{}",
        found.join("\n")
    );
}

/// The module path of a file under `src/` (`daemon/mod.rs` is `daemon`, `lib.rs` the root).
fn module_of(rel: &Path) -> Vec<String> {
    let mut parts: Vec<String> = rel
        .with_extension("")
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|p| p == "mod" || p == "lib") {
        parts.pop();
    }
    parts
}

/// The absolute module paths `code` names with `crate::`, `super::` or `self::`.
fn references(module: &[String], code: &str) -> Vec<Vec<String>> {
    let is_ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let mut out = Vec::new();
    let bytes: Vec<char> = code.chars().collect();
    let mut i = 0;
    while i < bytes.len() {
        let at_start = i == 0 || !is_ident(bytes[i - 1]) && bytes[i - 1] != ':';
        let rest: String = bytes[i..].iter().collect();
        let head = ["crate::", "super::", "self::"]
            .into_iter()
            .find(|h| at_start && rest.starts_with(h));
        let Some(_) = head else {
            i += 1;
            continue;
        };
        // The whole path: identifiers joined by `::`.
        let mut end = i;
        while end < bytes.len() && (is_ident(bytes[end]) || bytes[end] == ':') {
            end += 1;
        }
        let path: String = bytes[i..end].iter().collect();
        let mut segs: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
        let mut abs: Vec<String> = module.to_vec();
        match segs.first() {
            Some(&"crate") => {
                abs.clear();
                segs.remove(0);
            }
            Some(&"self") => {
                segs.remove(0);
            }
            _ => {}
        }
        while segs.first() == Some(&"super") {
            abs.pop();
            segs.remove(0);
        }
        abs.extend(segs.iter().map(|s| s.to_string()));
        out.push(abs);
        i = end.max(i + 1);
    }
    out
}

#[test]
fn no_two_files_of_the_library_import_each_other_round_a_loop() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let files = library_files();
    let modules: BTreeMap<Vec<String>, String> = files
        .iter()
        .map(|f| {
            let rel = f.strip_prefix(&src).unwrap();
            (module_of(rel), rel.display().to_string())
        })
        .collect();
    // file -> files it names (the longest module prefix that is a file), less its own
    // submodules (a parent declaring and re-exporting its children is structure).
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let me = module_of(rel);
        let name = rel.display().to_string();
        let text = std::fs::read_to_string(f).unwrap();
        let out = edges.entry(name.clone()).or_default();
        for (_, code) in shipped(&text) {
            for target in references(&me, &code) {
                let file = (0..=target.len())
                    .rev()
                    .find_map(|n| modules.get(&target[..n]).map(|f| (n, f)));
                let Some((n, file)) = file else { continue };
                let module = &target[..n];
                if *file != name && !module.starts_with(&me) {
                    out.insert(file.clone());
                }
            }
        }
    }
    // Depth-first search for a back edge.
    fn visit(
        n: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
        cycles: &mut Vec<String>,
    ) {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in edges.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                0 => visit(m, edges, state, stack, cycles),
                1 => {
                    let from = stack.iter().position(|s| s == m).unwrap();
                    let mut c = stack[from..].to_vec();
                    c.push(m.clone());
                    cycles.push(c.join(" -> "));
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
    }
    let (mut state, mut cycles) = (BTreeMap::new(), Vec::new());
    for n in edges.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            visit(n, &edges, &mut state, &mut Vec::new(), &mut cycles);
        }
    }
    assert!(edges.len() > 50, "only {} files", edges.len());
    assert!(cycles.is_empty(), "import cycles:\n{}", cycles.join("\n"));
}

#[test]
fn the_reference_finder_resolves_paths_as_rust_does() {
    let m: Vec<String> = vec!["daemon".into(), "outbox".into()];
    let r = references(
        &m,
        "use super::stream_out::StreamOutputs; use crate::contract::Message;",
    );
    assert_eq!(
        r,
        vec![
            vec!["daemon", "stream_out", "StreamOutputs"],
            vec!["contract", "Message"],
        ]
    );
    assert_eq!(
        references(&m, "super::super::filter::FilterStatus"),
        vec![vec!["filter", "FilterStatus"]]
    );
    assert!(references(&m, "let supercrate = 1; foo::crate_like").is_empty());
    assert_eq!(module_of(Path::new("daemon/mod.rs")), vec!["daemon"]);
    assert_eq!(module_of(Path::new("lib.rs")), Vec::<String>::new());
}

/// The groups `src/lib.rs` declares, top (1) to bottom: each `pub mod x;` belongs to the
/// `// N. ...` comment above it.
fn lib_groups(lib: &str) -> BTreeMap<String, u32> {
    let mut group = 0;
    let mut out = BTreeMap::new();
    for line in lib.lines() {
        let l = line.trim();
        if let Some(rest) = l.strip_prefix("// ") {
            if let Some((n, _)) = rest.split_once(". ") {
                if let Ok(n) = n.parse() {
                    group = n;
                }
            }
        } else if let Some(name) = l.strip_prefix("pub mod ").and_then(|r| r.strip_suffix(';')) {
            assert!(
                group > 0,
                "`pub mod {name};` comes before any `// N.` group in lib.rs"
            );
            out.insert(name.to_string(), group);
        }
    }
    out
}

#[test]
fn each_module_imports_only_from_its_group_of_lib_rs_or_below() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let groups = lib_groups(&std::fs::read_to_string(src.join("lib.rs")).unwrap());
    assert!(groups.len() >= 15, "lib.rs groups only {groups:?}");
    assert_eq!(groups.get("tools"), Some(&1), "the tools are the top group");
    let mut found = Vec::new();
    let mut checked = 0;
    for f in library_files() {
        let rel = f.strip_prefix(&src).unwrap();
        let me = module_of(rel);
        let Some(mine) = me.first().and_then(|m| groups.get(m)) else {
            continue;
        };
        checked += 1;
        let text = std::fs::read_to_string(&f).unwrap();
        for (line, code) in shipped(&text) {
            for target in references(&me, &code) {
                if let Some(theirs) = target.first().and_then(|m| groups.get(m)) {
                    if theirs < mine {
                        found.push(format!(
                            "{}:{line} (group {mine}) imports `{}` (group {theirs}): {}",
                            rel.display(),
                            target.join("::"),
                            code.trim()
                        ));
                    }
                }
            }
        }
    }
    assert!(checked > 100, "only {checked} files checked");
    assert!(found.is_empty(), "imports upwards:\n{}", found.join("\n"));
}

#[test]
fn the_group_check_reads_lib_rs_and_sees_an_upward_import() {
    let lib = "//! doc\n// 1. Tools.\npub mod tools;\n\n// 2. Core.\n#[cfg(x)]\npub mod core;\n";
    let g = lib_groups(lib);
    assert_eq!(g.get("tools"), Some(&1));
    assert_eq!(g.get("core"), Some(&2));
    // A file of group 2 naming the tools is what the check reports.
    let me = module_of(Path::new("core/a.rs"));
    let refs = references(&me, "use crate::tools::sim::Port;");
    assert_eq!(refs, vec![vec!["tools", "sim", "Port"]]);
    assert!(g[&refs[0][0]] < g[&me[0]]);
    // The unit tests of a file are not its shipped part.
    let text = "fn f() {}\n#[cfg(test)]\nmod tests {\n    use crate::tools::sim::rng::Rng;\n}\n";
    assert!(shipped(text).iter().all(|(_, c)| !c.contains("tools")));
    assert!(shipped("// not crate::tools::sim here\n")[0].1.is_empty());
}
