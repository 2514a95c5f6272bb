//! The architecture rules of docs/architecture.md, checked on the sources and on `cargo metadata`:
//!
//! - no module of any crate refers to a module that refers back to it, directly or through
//!   others (`module_graphs_have_no_cycles`);
//! - the crate graph keeps clap, indicatif and plotters out of every workspace library `render`
//!   builds on, the ASE reader depends on no workspace crate, the test kit is only ever a
//!   dev-dependency, and no crate depends on itself through normal or dev-dependencies
//!   (`crate_graph_is_layered`);
//! - library code returns typed errors (`library_code_has_no_string_errors`);
//! - exactly one function renames files into place (`one_function_performs_atomic_writes`).
//!
//! A reference is any `crate::`, `super::` or `self::` path in code or documentation (a doc link
//! is a dependency a reader follows), and in a module with children any path that starts with a
//! child's name. Paths are resolved through `pub use` re-exports to the module that defines the
//! item, so `super::Beckmann` in `ndf/classic.rs` names `ndf/beckmann.rs`, not `ndf/mod.rs`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use pnd_integration::repo_root;

/// One module of a crate: its path from the crate root and the file that holds it.
#[derive(Debug, Clone)]
struct Module {
    path: Vec<String>,
    file: PathBuf,
    /// Child modules declared with `mod name;` (files) or `mod name {` (inline, kept in this file).
    children: BTreeSet<String>,
    /// `pub use` re-exports: exported name → the path it stands for (relative to this module).
    reexports: BTreeMap<String, Vec<String>>,
    /// Glob re-exports `pub use path::*`.
    globs: Vec<Vec<String>>,
    /// Paths this module's text refers to, as written, with where they start.
    refs: Vec<(Origin, Vec<String>)>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Origin {
    Crate,
    /// `super::` repeated this many times, from an inline module when `inline` (one level deeper).
    Super {
        count: usize,
        inline: bool,
    },
    SelfMod,
    /// A path starting with a child module's name.
    Child,
}

/// Source text without `//` comments that are not documentation, string contents blanked.
fn strip(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("///") || t.starts_with("//!") {
            out.push_str(line);
            out.push('\n');
            continue;
        }
        let mut in_str = false;
        let mut prev = ' ';
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            if in_str {
                if c == '"' && prev != '\\' {
                    in_str = false;
                    out.push('"');
                } else {
                    out.push(' ');
                }
                prev = if prev == '\\' && c == '\\' { ' ' } else { c };
                continue;
            }
            if c == '/' && chars.peek() == Some(&'/') {
                break;
            }
            if c == '"' && prev != '\'' {
                in_str = true;
            }
            out.push(c);
            prev = c;
        }
        out.push('\n');
    }
    out
}

fn is_ident_char(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Expands one `use` tree (`a::{b, c::{d, e as f}}`) into (path, exported name) pairs.
fn expand_use(tree: &str) -> Vec<(Vec<String>, String)> {
    let tree: String = tree.chars().filter(|c| !c.is_whitespace()).collect();
    let mut out = Vec::new();
    fn rec(prefix: &[String], s: &str, out: &mut Vec<(Vec<String>, String)>) {
        // Split `s` at top-level commas.
        let mut depth = 0;
        let mut start = 0;
        let bytes: Vec<char> = s.chars().collect();
        let mut parts = Vec::new();
        for (i, &c) in bytes.iter().enumerate() {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    parts.push(bytes[start..i].iter().collect::<String>());
                    start = i + 1;
                }
                _ => {}
            }
        }
        parts.push(bytes[start..].iter().collect::<String>());
        for part in parts {
            if part.is_empty() {
                continue;
            }
            if let Some(open) = part.find('{') {
                let head = &part[..open];
                let inner = &part[open + 1..part.len().saturating_sub(1)];
                let mut p = prefix.to_vec();
                p.extend(head.split("::").filter(|x| !x.is_empty()).map(String::from));
                rec(&p, inner, out);
            } else {
                let (path, alias) = match part.split_once("as") {
                    Some((a, b)) if !b.is_empty() && !a.ends_with(':') => (a.to_string(), Some(b.to_string())),
                    _ => (part.clone(), None),
                };
                let mut p = prefix.to_vec();
                p.extend(path.split("::").filter(|x| !x.is_empty()).map(String::from));
                if p.last().is_some_and(|l| l == "self") {
                    p.pop();
                }
                let name = alias.unwrap_or_else(|| p.last().cloned().unwrap_or_default());
                out.push((p, name));
            }
        }
    }
    rec(&[], &tree, &mut out);
    out
}

/// The text of every `use` statement (`pub` or not) in `code`, with its visibility.
fn use_statements(code: &str) -> Vec<(bool, String)> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("use ") {
        let before = rest[..i].chars().last();
        let at_start = before.is_none_or(|c| !is_ident_char(c));
        let line_start = rest[..i].rfind('\n').map_or(0, |n| n + 1);
        let prefix = rest[line_start..i].trim();
        let visible = prefix.starts_with("pub");
        let plain = prefix.is_empty() || visible;
        let tail = &rest[i + 4..];
        let end = tail.find(';').unwrap_or(tail.len());
        if at_start && plain && !rest[line_start..i].trim_start().starts_with("///") {
            out.push((visible, tail[..end].to_string()));
        }
        rest = &tail[end.min(tail.len())..];
    }
    out
}

/// Every `crate::…`, `super::…` and `self::…` path in `text`, and every path that starts with one
/// of `children` (only in code, not after `::`, and not in `mod` declarations).
fn paths_in(text: &str, children: &BTreeSet<String>, inline_from: usize) -> Vec<(Origin, Vec<String>)> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    let mut offset = 0usize;
    while i < chars.len() {
        let c = chars[i];
        if !is_ident_char(c) || (i > 0 && (is_ident_char(chars[i - 1]) || chars[i - 1] == ':')) {
            offset += c.len_utf8();
            i += 1;
            continue;
        }
        // Read a path `a::b::c`.
        let start = i;
        let mut segs = Vec::new();
        loop {
            let s = i;
            while i < chars.len() && is_ident_char(chars[i]) {
                i += 1;
            }
            segs.push(chars[s..i].iter().collect::<String>());
            if i + 2 < chars.len() && chars[i] == ':' && chars[i + 1] == ':' && is_ident_char(chars[i + 2]) {
                i += 2;
            } else {
                break;
            }
        }
        let byte = offset;
        offset += chars[start..i].iter().map(|c| c.len_utf8()).sum::<usize>();
        if segs.len() < 2 && !(segs.len() == 1 && (segs[0] == "crate")) {
            continue;
        }
        let inline = byte >= inline_from;
        match segs[0].as_str() {
            "crate" => out.push((Origin::Crate, segs[1..].to_vec())),
            "self" => out.push((Origin::SelfMod, segs[1..].to_vec())),
            "super" => {
                let count = segs.iter().take_while(|s| *s == "super").count();
                out.push((Origin::Super { count, inline }, segs[count..].to_vec()));
            }
            first if children.contains(first) => out.push((Origin::Child, segs)),
            _ => {}
        }
    }
    out
}

/// Reads the module tree of the crate whose root file is `root`.
fn read_crate(root: &Path) -> BTreeMap<Vec<String>, Module> {
    let mut modules = BTreeMap::new();
    let mut todo = vec![(Vec::<String>::new(), root.to_path_buf())];
    while let Some((path, file)) = todo.pop() {
        let text = std::fs::read_to_string(&file).unwrap_or_default();
        let code = strip(&text);
        let dir = if path.is_empty() || file.file_name().is_some_and(|n| n == "mod.rs") {
            file.parent().map(Path::to_path_buf).unwrap_or_default()
        } else {
            file.with_extension("")
        };
        let mut children = BTreeSet::new();
        let mut inline_from = usize::MAX;
        let mut offset = 0;
        for line in code.lines() {
            let t = line.trim_start();
            let t = t.strip_prefix("pub(crate) ").or_else(|| t.strip_prefix("pub ")).unwrap_or(t);
            if let Some(rest) = t.strip_prefix("mod ") {
                let name: String = rest.chars().take_while(|&c| is_ident_char(c)).collect();
                let after = rest[name.len()..].trim_start();
                if after.starts_with(';') {
                    let a = dir.join(format!("{name}.rs"));
                    let b = dir.join(&name).join("mod.rs");
                    let f = if a.exists() { a } else { b };
                    let mut p = path.clone();
                    p.push(name.clone());
                    todo.push((p, f));
                    children.insert(name);
                } else if after.starts_with('{') {
                    inline_from = inline_from.min(offset);
                }
            }
            offset += line.len() + 1;
        }
        let mut reexports = BTreeMap::new();
        let mut globs = Vec::new();
        for (visible, tree) in use_statements(&code) {
            if !visible {
                continue;
            }
            for (p, name) in expand_use(&tree) {
                if name == "*" {
                    let mut p = p;
                    p.pop();
                    globs.push(p);
                } else {
                    reexports.insert(name, p);
                }
            }
        }
        let refs = paths_in(&code, &children, inline_from);
        modules.insert(path.clone(), Module { path, file, children, reexports, globs, refs });
    }
    modules
}

/// The module that defines what `path` (relative to module `from`, written with `origin`) names.
fn resolve(
    modules: &BTreeMap<Vec<String>, Module>,
    from: &[String],
    origin: Origin,
    path: &[String],
    depth: usize,
) -> Option<Vec<String>> {
    let mut base: Vec<String> = match origin {
        Origin::Crate => Vec::new(),
        Origin::SelfMod | Origin::Child => from.to_vec(),
        Origin::Super { count, inline } => {
            let up = if inline { count - 1 } else { count };
            from[..from.len().checked_sub(up)?].to_vec()
        }
    };
    let mut rest = path;
    while let Some((first, tail)) = rest.split_first() {
        let m = modules.get(&base)?;
        if m.children.contains(first) && modules.contains_key(&[base.clone(), vec![first.clone()]].concat()) {
            base.push(first.clone());
            rest = tail;
            continue;
        }
        if depth < 8 {
            if let Some(target) = m.reexports.get(first) {
                // A re-export: `pub use child::Name` (relative) or `pub use crate::a::Name`.
                let (o, p) = match target.first().map(String::as_str) {
                    Some("crate") => (Origin::Crate, target[1..].to_vec()),
                    Some("super") => (Origin::Super { count: 1, inline: false }, target[1..].to_vec()),
                    Some("self") => (Origin::SelfMod, target[1..].to_vec()),
                    _ => (Origin::SelfMod, target.clone()),
                };
                let mut p = p;
                p.extend(tail.iter().cloned());
                return resolve(modules, &base, o, &p, depth + 1).or(Some(base));
            }
            for g in &m.globs {
                let mut p = g.clone();
                p.push(first.clone());
                if let Some(r) = resolve(modules, &base, Origin::SelfMod, &p, depth + 1)
                    && r != base
                {
                    return Some(r);
                }
            }
        }
        break;
    }
    Some(base)
}

/// Module → modules it refers to.
fn graph(modules: &BTreeMap<Vec<String>, Module>) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let mut g: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for m in modules.values() {
        let edges = g.entry(m.path.clone()).or_default();
        for (origin, p) in &m.refs {
            if let Some(t) = resolve(modules, &m.path, *origin, p, 0)
                && t != m.path
                && !(m.path.starts_with(&t) && t.is_empty())
            {
                edges.insert(t);
            }
        }
    }
    g
}

/// Strongly connected components with more than one module (Tarjan).
fn cycles(g: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Vec<Vec<Vec<String>>> {
    struct T<'a> {
        g: &'a BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        index: BTreeMap<Vec<String>, usize>,
        low: BTreeMap<Vec<String>, usize>,
        stack: Vec<Vec<String>>,
        on: BTreeSet<Vec<String>>,
        next: usize,
        out: Vec<Vec<Vec<String>>>,
    }
    fn visit(t: &mut T, v: &Vec<String>) {
        t.index.insert(v.clone(), t.next);
        t.low.insert(v.clone(), t.next);
        t.next += 1;
        t.stack.push(v.clone());
        t.on.insert(v.clone());
        let succ: Vec<Vec<String>> = t.g.get(v).map(|s| s.iter().cloned().collect()).unwrap_or_default();
        for w in succ {
            if !t.index.contains_key(&w) {
                visit(t, &w);
                let lw = t.low[&w];
                let lv = t.low.get_mut(v).expect("visited");
                *lv = (*lv).min(lw);
            } else if t.on.contains(&w) {
                let iw = t.index[&w];
                let lv = t.low.get_mut(v).expect("visited");
                *lv = (*lv).min(iw);
            }
        }
        if t.low[v] == t.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = t.stack.pop() {
                t.on.remove(&w);
                let done = &w == v;
                comp.push(w);
                if done {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                t.out.push(comp);
            }
        }
    }
    let mut t =
        T { g, index: BTreeMap::new(), low: BTreeMap::new(), stack: Vec::new(), on: BTreeSet::new(), next: 0, out: Vec::new() };
    for v in g.keys() {
        if !t.index.contains_key(v) {
            visit(&mut t, v);
        }
    }
    t.out
}

/// `cargo metadata --no-deps` of the workspace.
fn metadata() -> serde_json::Value {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(repo_root())
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "cargo metadata: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON")
}

/// Every crate root of the workspace: (package, target kind, root file).
fn crate_roots(meta: &serde_json::Value) -> Vec<(String, String, PathBuf)> {
    let mut out = Vec::new();
    for p in meta["packages"].as_array().into_iter().flatten() {
        for t in p["targets"].as_array().into_iter().flatten() {
            let kind = t["kind"][0].as_str().unwrap_or("").to_string();
            if kind == "lib" || kind == "bin" {
                out.push((
                    p["name"].as_str().unwrap_or("").to_string(),
                    kind,
                    PathBuf::from(t["src_path"].as_str().unwrap_or("")),
                ));
            }
        }
    }
    out
}

fn name(p: &[String]) -> String {
    if p.is_empty() { "crate".into() } else { p.join("::") }
}

#[test]
fn module_graphs_have_no_cycles() {
    let meta = metadata();
    let mut problems = Vec::new();
    let mut checked = 0;
    for (package, kind, root) in crate_roots(&meta) {
        let modules = read_crate(&root);
        checked += modules.len();
        for c in cycles(&graph(&modules)) {
            let names: Vec<String> = c.iter().map(|p| name(p)).collect();
            problems.push(format!("{package} ({kind}): {}", names.join(" ⇄ ")));
        }
    }
    assert!(checked > 50, "only {checked} modules read");
    assert!(problems.is_empty(), "module cycles:\n{}", problems.join("\n"));
}

/// Workspace package → (dependency, kind) for its workspace and external dependencies.
fn dependencies(meta: &serde_json::Value) -> BTreeMap<String, Vec<(String, String)>> {
    let mut out = BTreeMap::new();
    for p in meta["packages"].as_array().into_iter().flatten() {
        let deps = p["dependencies"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|d| (d["name"].as_str().unwrap_or("").to_string(), d["kind"].as_str().unwrap_or("normal").to_string()))
            .collect();
        out.insert(p["name"].as_str().unwrap_or("").to_string(), deps);
    }
    out
}

#[test]
fn crate_graph_is_layered() {
    let meta = metadata();
    let deps = dependencies(&meta);
    let workspace: BTreeSet<String> = deps.keys().cloned().collect();
    let has_lib = |p: &str| crate_roots(&meta).iter().any(|(n, k, _)| n == p && k == "lib");
    // The workspace libraries render is built on, through normal dependencies.
    let mut below = BTreeSet::new();
    let mut todo = vec!["render".to_string()];
    while let Some(p) = todo.pop() {
        for (d, kind) in deps.get(&p).into_iter().flatten() {
            if kind == "normal" && workspace.contains(d) && below.insert(d.clone()) {
                todo.push(d.clone());
            }
        }
    }
    assert!(below.contains("pnd-bake") && below.contains("ase-scene"), "{below:?}");
    for p in &below {
        assert!(has_lib(p), "{p} is a dependency of render but has no library");
        for (d, _) in &deps[p] {
            assert!(!["clap", "indicatif", "plotters"].contains(&d.as_str()), "{p} (under render) depends on {d}");
        }
    }
    for (d, _) in &deps["ase-scene"] {
        assert!(!workspace.contains(d), "ase-scene depends on the workspace crate {d}");
    }
    for (p, ds) in &deps {
        for (d, kind) in ds {
            if d == "pnd-testkit" {
                assert_eq!(kind, "dev", "{p} depends on the test kit as a {kind} dependency");
            }
        }
    }
    // No package reaches itself through normal and dev-dependencies.
    for start in &workspace {
        let mut seen = BTreeSet::new();
        let mut todo: Vec<String> = deps[start].iter().filter(|(d, _)| workspace.contains(d)).map(|(d, _)| d.clone()).collect();
        while let Some(p) = todo.pop() {
            assert_ne!(&p, start, "{start} depends on itself through its (dev-)dependencies");
            if seen.insert(p.clone()) {
                todo.extend(deps[&p].iter().filter(|(d, k)| workspace.contains(d) && k != "build").map(|(d, _)| d.clone()));
            }
        }
    }
}

/// The `.rs` files of every library crate's module tree.
fn library_files(meta: &serde_json::Value) -> Vec<PathBuf> {
    crate_roots(meta)
        .into_iter()
        .filter(|(_, kind, _)| kind == "lib")
        .flat_map(|(_, _, root)| read_crate(&root).into_values().map(|m| m.file))
        .collect()
}

/// The generic arguments of every `Result<…>` in `code`, split at top-level commas.
fn result_arguments(code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("Result<") {
        let tail = &rest[i + 7..];
        let mut depth = 1;
        let mut args = vec![String::new()];
        let mut end = tail.len();
        for (k, c) in tail.char_indices() {
            match c {
                '<' | '(' | '[' => depth += 1,
                '>' | ')' | ']' => {
                    depth -= 1;
                    if depth == 0 {
                        end = k;
                        break;
                    }
                }
                ',' if depth == 1 => {
                    args.push(String::new());
                    continue;
                }
                _ => {}
            }
            if let Some(a) = args.last_mut() {
                a.push(c);
            }
        }
        out.push(args.into_iter().map(|a| a.trim().to_string()).collect());
        rest = &tail[end.min(tail.len())..];
    }
    out
}

#[test]
fn library_code_has_no_string_errors() {
    let meta = metadata();
    let mut problems = Vec::new();
    for file in library_files(&meta) {
        let code = strip(&std::fs::read_to_string(&file).unwrap_or_default());
        let code: String = code.lines().filter(|l| !l.trim_start().starts_with("//")).collect::<Vec<_>>().join("\n");
        for args in result_arguments(&code) {
            if args.len() == 2 && (args[1] == "String" || args[1] == "&'static str" || args[1] == "&str") {
                problems.push(format!("{}: Result<{}, {}>", file.display(), args[0], args[1]));
            }
        }
        for (n, line) in code.lines().enumerate() {
            let l: String = line.chars().filter(|c| !c.is_whitespace()).collect();
            if l.contains(".to_string())") && l.contains("map_err(|") {
                problems.push(format!("{}:{}: error flattened to a string: {}", file.display(), n + 1, line.trim()));
            }
        }
    }
    assert!(problems.is_empty(), "string errors in library code:\n{}", problems.join("\n"));
}

/// `file:line` of every code line (comments left out) of every crate's modules that contains
/// one of `patterns`, sorted.
fn code_lines_containing(meta: &serde_json::Value, patterns: &[&str]) -> Vec<String> {
    let mut sites = Vec::new();
    for (_, _, root) in crate_roots(meta) {
        for m in read_crate(&root).into_values() {
            let code = strip(&std::fs::read_to_string(&m.file).unwrap_or_default());
            for (n, line) in code.lines().enumerate() {
                if !line.trim_start().starts_with("//") && patterns.iter().any(|p| line.contains(p)) {
                    sites.push(format!("{}:{}", m.file.strip_prefix(repo_root()).unwrap_or(&m.file).display(), n + 1));
                }
            }
        }
    }
    sites.sort();
    sites.dedup();
    sites
}

#[test]
fn one_function_performs_atomic_writes() {
    let sites = code_lines_containing(&metadata(), &[".persist(", "persist_noclobber(", "fs::rename(", ".keep()"]);
    assert_eq!(sites.len(), 1, "renames into place at {sites:?}");
    assert!(sites[0].contains("crates/pnd-format/src/atomic.rs:"), "{sites:?}");
}

#[test]
fn nothing_is_leaked_to_get_a_static_lifetime() {
    // A mixture that must outlive its users is owned by its view (pnd_query::MixtureView::shared).
    let sites = code_lines_containing(&metadata(), &["Box::leak("]);
    assert!(sites.is_empty(), "Box::leak at {sites:?}");
}

#[test]
fn the_cycle_check_sees_imports_doc_links_and_re_exports() {
    let dir = tempfile::tempdir().expect("tempdir");
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::create_dir_all(p.parent().expect("parent")).expect("mkdir");
        std::fs::write(p, text).expect("write");
    };
    write("lib.rs", "mod a;\nmod b;\nmod c;\nmod d;\npub use d::Thing;\n");
    // a ⇄ b through a `use` and a doc link.
    write("a.rs", "use crate::b::B;\npub struct A;\n");
    write("b.rs", "/// Made from [`crate::a::A`].\npub struct B;\n");
    // c → d through the root's re-export, d → c by `super::`: a cycle only after resolution.
    write("c.rs", "use crate::Thing;\npub struct C;\n");
    write("d/mod.rs", "mod e;\npub use e::Thing;\n");
    write("d/e.rs", "use super::super::c::C;\npub struct Thing(C);\n");
    let found = cycles(&graph(&read_crate(&dir.path().join("lib.rs"))));
    let names: Vec<Vec<String>> = found.iter().map(|c| c.iter().map(|p| name(p)).collect()).collect();
    assert!(names.contains(&vec!["a".to_string(), "b".to_string()]), "{names:?}");
    assert!(names.iter().any(|c| c.contains(&"c".to_string()) && c.contains(&"d::e".to_string())), "{names:?}");
}
