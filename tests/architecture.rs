//! The architecture's rules, checked on the source tree (README → Layout):
//!
//! * **compute crates** (deterministic; usable from tests, the in-process
//!   mission, the ground's simulations and Python) have no zenoh, tokio or
//!   clap anywhere in their normal dependency tree, and depend on no
//!   process crate;
//! * the RTA crate depends on no other halo crate than the physics one;
//! * within a crate, no module imports one that imports it back (sibling
//!   modules form no cycle; a module's submodules count as part of it);
//! * no source file is longer than 800 lines.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Crates that compute, and crates that run a process, bottom up.
const COMPUTE: [&str; 7] = [
    "halo-proto",
    "halo-physics",
    "halo-world",
    "halo-rta",
    "halo-flight",
    "halo-mission",
    "halo-learn",
];
const PROCESS: [&str; 5] = [
    "halo-link",
    "halo-dynamics",
    "halo-agent",
    "halo-ground",
    "halo",
];
const TRANSPORT: [&str; 3] = ["zenoh", "tokio", "clap"];
const MAX_LINES: usize = 800;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// Package names in `crate`'s normal dependency tree (itself included).
fn normal_tree(krate: &str) -> BTreeSet<String> {
    let out = Command::new(env!("CARGO"))
        .current_dir(root())
        .args([
            "tree",
            "--offline",
            "--locked",
            "-p",
            krate,
            "-e",
            "normal",
            "--prefix",
            "none",
            "--format",
            "{p}",
        ])
        .output()
        .expect("run cargo tree");
    assert!(
        out.status.success(),
        "cargo tree -p {krate}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_string)
        .collect()
}

#[test]
fn compute_crates_link_no_transport_and_no_process_crate() {
    for krate in COMPUTE {
        let tree = normal_tree(krate);
        for bad in TRANSPORT.iter().chain(PROCESS.iter()) {
            assert!(
                !tree.contains(*bad),
                "{krate} depends on {bad} (cargo tree -p {krate} -e normal)"
            );
        }
    }
    let rta: Vec<String> = normal_tree("halo-rta")
        .into_iter()
        .filter(|p| p.starts_with("halo-") && p != "halo-rta")
        .collect();
    assert_eq!(
        rta,
        ["halo-physics"],
        "the RTA depends on halo crates {rta:?}"
    );
}

/// Every `.rs` file under `dir`.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        let name = e.file_name();
        if p.is_dir() {
            if name != "target" && name != ".git" {
                rust_files(&p, out);
            }
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_source_file_is_longer_than_800_lines() {
    let mut files = Vec::new();
    rust_files(&root(), &mut files);
    assert!(files.len() > 50, "found only {} files", files.len());
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let n = std::fs::read_to_string(f).ok()?.lines().count();
            (n > MAX_LINES).then(|| format!("{} ({n} lines)", f.display()))
        })
        .collect();
    assert!(long.is_empty(), "files over {MAX_LINES} lines: {long:?}");
}

/// A crate's modules: path (`["filter", "thrust"]`) → source text without comments.
fn modules(src: &Path) -> BTreeMap<Vec<String>, String> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files
        .into_iter()
        .map(|f| {
            let rel = f.strip_prefix(src).expect("under src");
            let mut path: Vec<String> = rel
                .iter()
                .map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string())
                .collect();
            if matches!(
                path.last().map(String::as_str),
                Some("mod" | "lib" | "main")
            ) {
                path.pop();
            }
            let text = std::fs::read_to_string(&f).unwrap_or_default();
            let code: String = text
                .lines()
                .map(|l| l.split("//").next().unwrap_or(""))
                .collect::<Vec<_>>()
                .join("\n");
            (path, code)
        })
        .collect()
}

/// The module paths a file's code names: `crate::a::b`, `super::x`, and,
/// in a module with submodules, `child::x`; each resolved to the longest
/// known module prefix.
fn references(me: &[String], code: &str, known: &BTreeSet<Vec<String>>) -> BTreeSet<Vec<String>> {
    let mut out = BTreeSet::new();
    let bytes = code.as_bytes();
    let ident = |b: u8| b.is_ascii_alphanumeric() || b == b'_';
    let mut i = 0;
    while i < bytes.len() {
        if !ident(bytes[i]) || (i > 0 && (ident(bytes[i - 1]) || bytes[i - 1] == b':')) {
            i += 1;
            continue;
        }
        // A path a::b::c starting here.
        let mut segs = Vec::new();
        let mut j = i;
        loop {
            let s = j;
            while j < bytes.len() && ident(bytes[j]) {
                j += 1;
            }
            segs.push(code[s..j].to_string());
            if code[j..].starts_with("::") && j + 2 < bytes.len() && ident(bytes[j + 2]) {
                j += 2;
            } else {
                break;
            }
        }
        i = j.max(i + 1);
        if segs.len() < 2 {
            continue;
        }
        let mut base: Vec<String> = match segs[0].as_str() {
            "crate" => Vec::new(),
            "super" => {
                let mut b = me.to_vec();
                b.pop();
                b
            }
            "self" => me.to_vec(),
            first => {
                let mut child = me.to_vec();
                child.push(first.to_string());
                if !known.contains(&child) {
                    continue;
                }
                me.to_vec()
            }
        };
        let rest = if matches!(segs[0].as_str(), "crate" | "super" | "self") {
            &segs[1..]
        } else {
            &segs[..]
        };
        let mut best = None;
        for s in rest {
            base.push(s.clone());
            if known.contains(&base) {
                best = Some(base.clone());
            } else {
                break;
            }
        }
        if let Some(b) = best {
            out.insert(b);
        }
    }
    out
}

/// A cycle among sibling modules of one crate, if any.
fn sibling_cycle(src: &Path) -> Option<Vec<String>> {
    let mods = modules(src);
    let known: BTreeSet<Vec<String>> = mods.keys().cloned().collect();
    // Sibling edges: A → B when code in A's subtree names B's subtree.
    let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (me, code) in &mods {
        for r in references(me, code, &known) {
            // The nearest common ancestor's children on each side.
            let common = me.iter().zip(&r).take_while(|(a, b)| a == b).count();
            if common >= me.len() || common >= r.len() {
                continue; // an ancestor or descendant: one module
            }
            let a = me[..=common].to_vec();
            let b = r[..=common].to_vec();
            edges.entry(a).or_default().insert(b);
        }
    }
    // Depth-first search for a back edge.
    fn visit(
        n: &Vec<String>,
        edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        state: &mut BTreeMap<Vec<String>, u8>,
        stack: &mut Vec<Vec<String>>,
    ) -> Option<Vec<String>> {
        state.insert(n.clone(), 1);
        stack.push(n.clone());
        for m in edges.get(n).into_iter().flatten() {
            match state.get(m).copied().unwrap_or(0) {
                1 => {
                    let k = stack.iter().position(|x| x == m).unwrap_or(0);
                    let mut cycle: Vec<String> = stack[k..].iter().map(|p| p.join("::")).collect();
                    cycle.push(m.join("::"));
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(m, edges, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.clone(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in edges.keys() {
        if state.get(n).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(n, &edges, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn no_module_imports_one_that_imports_it_back() {
    let mut srcs = Vec::new();
    for dir in [
        "proto",
        "proto/link",
        "dynamics-server",
        "dynamics-server/physics",
        "dynamics-server/world",
        "agent",
        "agent/rta",
        "agent/flight",
        "agent/mission",
        "agent/learn",
        "ground",
        "deploy",
    ] {
        let src = root().join(dir).join("src");
        assert!(src.is_dir(), "{} is missing", src.display());
        srcs.push(src);
    }
    let cycles: Vec<String> = srcs
        .iter()
        .filter_map(|s| sibling_cycle(s).map(|c| format!("{}: {}", s.display(), c.join(" → "))))
        .collect();
    assert!(cycles.is_empty(), "import cycles: {cycles:#?}");
}

#[test]
fn the_cycle_check_finds_a_cycle() {
    let dir = std::env::temp_dir().join(format!("halo-arch-{}", std::process::id()));
    let src = dir.join("src");
    std::fs::create_dir_all(src.join("b")).unwrap();
    std::fs::write(src.join("lib.rs"), "mod a;\nmod b;\n").unwrap();
    std::fs::write(src.join("a.rs"), "use crate::b::inner::X;\n").unwrap();
    std::fs::write(src.join("b/mod.rs"), "mod inner;\n").unwrap();
    std::fs::write(src.join("b/inner.rs"), "pub struct X(crate::a::Y);\n").unwrap();
    let found = sibling_cycle(&src);
    std::fs::write(src.join("b/inner.rs"), "pub struct X; // crate::a::Y\n").unwrap();
    let after = sibling_cycle(&src);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(found, Some(vec!["a".to_string(), "b".into(), "a".into()]));
    assert_eq!(after, None);
}

#[test]
fn every_test_a_requirements_table_names_exists() {
    let mut files = Vec::new();
    rust_files(&root(), &mut files);
    let code: String = files
        .iter()
        .filter_map(|f| std::fs::read_to_string(f).ok())
        .collect();
    let table = std::fs::read_to_string(root().join("agent/rta/README.md")).expect("RTA README");
    let mut named = 0;
    for row in table.lines().filter(|l| l.starts_with("| RTA-")) {
        let cells: Vec<&str> = row.split('|').collect();
        let verified = cells.get(3).copied().unwrap_or("");
        assert!(verified.contains('`'), "{row}: no verifying test");
        for token in verified.split('`').skip(1).step_by(2) {
            if !token
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b':')
            {
                continue;
            }
            let name = token.rsplit("::").next().unwrap_or(token);
            if name.matches('_').count() < 2 {
                continue;
            }
            named += 1;
            assert!(
                code.contains(&format!("fn {name}(")),
                "{row}: no test `{name}` in the tree"
            );
        }
    }
    assert!(named >= 20, "only {named} tests named");
}
