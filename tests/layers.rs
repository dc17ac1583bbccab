//! The layering rules, checked on the source (docs/architecture.md, "Layers"):
//!
//! - nothing in the service, the replay and the layers below the simulator imports `sim`;
//! - the wire contract and the outputs import nothing of the estimator (`estimator`,
//!   `filter`, `pipeline`): the messages are plain data, `to_wire.rs` makes them;
//! - no two files of the library import each other, directly or round a loop.
//!
//! Unit tests (from a `#[cfg(test)]` line on, and `tests.rs` files) may use anything as a
//! source of test data; the shipped code may not.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The directories and files under `src/` that must not import the simulator.
const BELOW_SIM: [&str; 11] = [
    "daemon",
    "stream",
    "estimator",
    "filter",
    "protocol",
    "pipeline.rs",
    "settings.rs",
    "replay.rs",
    "contract",
    "export",
    "to_wire.rs",
];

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

/// Lines of `text` before its first `#[cfg(test)]` that name the simulator module.
fn sim_imports(text: &str) -> Vec<(usize, String)> {
    text.lines()
        .enumerate()
        .take_while(|(_, l)| l.trim() != "#[cfg(test)]")
        .filter(|(_, l)| {
            let code = l.split("//").next().unwrap_or("");
            code.contains("crate::sim")
                || code.contains("super::sim")
                || code.contains("attituded::sim")
        })
        .map(|(i, l)| (i + 1, l.trim().to_string()))
        .collect()
}

#[test]
fn nothing_below_the_simulator_imports_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    for part in BELOW_SIM {
        let p = src.join(part);
        assert!(p.exists(), "{} is gone: update BELOW_SIM", p.display());
        rust_files(&p, &mut files);
    }
    assert!(files.len() > 20, "only {} files found", files.len());
    let mut found = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for (line, what) in sim_imports(&text) {
            found.push(format!("{}:{line}: {what}", f.display()));
        }
    }
    assert!(found.is_empty(), "imports of sim:\n{}", found.join("\n"));
}

#[test]
fn the_check_sees_an_import_and_skips_unit_tests() {
    let old = "use super::queue::DropOldestQueue;\nuse crate::sim::Port;\n";
    assert_eq!(
        sim_imports(old),
        vec![(2, "use crate::sim::Port;".to_string())]
    );
    let inline = "    let x = crate::sim::rng::Rng::new(1);\n";
    assert_eq!(sim_imports(inline).len(), 1);
    let in_tests = "fn f() {}\n#[cfg(test)]\nmod tests {\n    use crate::sim::rng::Rng;\n}\n";
    assert!(sim_imports(in_tests).is_empty());
    assert!(sim_imports("// not crate::sim here\n").is_empty());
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
