//! The library's modules form no import cycle: no module uses a module that uses it back,
//! directly or through a longer circle. Checked on the source text, at two levels:
//! - files (every `src/**/*.rs` is a module: `sim`, `breakage::commit`, ...);
//! - top-level modules (`sim`, `breakage`, ...; a file's uses count for its top-level module).
//!
//! A use is any path `crate::a::b…` (in a `use` line or written inline), `super::x…`, or a child
//! module's name `x::` in the file that declares `mod x`; it names the deepest module file it
//! reaches. Comments and `#[cfg(test)]` sections are skipped. `cargo test --test module_graph --
//! --nocapture` prints the top-level graph.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Every `.rs` file under `dir`.
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("read src") {
        let p = e.expect("dir entry").path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Module path of a source file: `src/a/b.rs` and `src/a/b/mod.rs` are `a::b`; lib.rs is "".
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).expect("under src").with_extension("");
    let mut parts: Vec<String> = rel.iter().map(|s| s.to_string_lossy().into_owned()).collect();
    if matches!(parts.last().map(String::as_str), Some("mod" | "lib" | "main")) {
        parts.pop();
    }
    parts.join("::")
}

/// The code of a file without comments, string literals' contents and `#[cfg(test)]` items.
fn code(text: &str) -> String {
    let text = match text.find("#[cfg(test)]") {
        Some(k) => &text[..k],
        None => text,
    };
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let line = match line.find("//") {
            Some(k) => &line[..k],
            None => line,
        };
        // Drop string literals (scene text in fixtures mentions names like `run::`).
        let mut in_str = false;
        let mut prev = ' ';
        for c in line.chars() {
            if c == '"' && prev != '\\' {
                in_str = !in_str;
            } else if !in_str {
                out.push(c);
            }
            prev = c;
        }
        out.push('\n');
    }
    out
}

/// Identifier-path segments following `prefix` at each occurrence, e.g. `crate::a::b::C` →
/// ["a", "b", "C"]; a brace group `crate::{a, b::c}` gives one path per member.
fn paths_after(code: &str, prefix: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let bytes = code.as_bytes();
    let mut from = 0;
    while let Some(k) = code[from..].find(prefix) {
        let start = from + k;
        from = start + prefix.len();
        let before = if start == 0 { b' ' } else { bytes[start - 1] };
        if before.is_ascii_alphanumeric() || before == b'_' {
            continue;
        }
        let rest = &code[from..];
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for member in group[..end].split(',') {
                let seg: Vec<String> =
                    member.trim().split("::").map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect();
                if !seg.is_empty() {
                    out.push(seg);
                }
            }
        } else {
            let end = rest.find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':')).unwrap_or(rest.len());
            let seg: Vec<String> = rest[..end].split("::").filter(|s| !s.is_empty()).map(str::to_string).collect();
            if !seg.is_empty() {
                out.push(seg);
            }
        }
    }
    out
}

/// The deepest module named by `base` followed by the leading segments of `seg`.
fn resolve(mods: &BTreeSet<String>, base: &[String], seg: &[String]) -> Option<String> {
    (1..=seg.len()).rev().find_map(|k| {
        let name: Vec<String> = base.iter().cloned().chain(seg[..k].iter().cloned()).collect();
        let name = name.join("::");
        mods.contains(&name).then_some(name)
    })
}

/// Module graph: module → modules it uses (itself excluded).
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut list = Vec::new();
    files(&src, &mut list);
    let named: Vec<(String, PathBuf)> = list.iter().map(|f| (module_of(&src, f), f.clone())).collect();
    let mods: BTreeSet<String> = named.iter().map(|(m, _)| m.clone()).collect();
    let mut g = BTreeMap::new();
    for (m, f) in &named {
        if f.ends_with("main.rs") {
            continue; // the binary, not a library module
        }
        let text = code(&std::fs::read_to_string(f).expect("read source"));
        let here: Vec<String> = if m.is_empty() { Vec::new() } else { m.split("::").map(str::to_string).collect() };
        let parent = &here[..here.len().saturating_sub(1)];
        let mut uses = BTreeSet::new();
        for seg in paths_after(&text, "crate::") {
            uses.extend(resolve(&mods, &[], &seg));
        }
        for seg in paths_after(&text, "super::") {
            uses.extend(resolve(&mods, parent, &seg));
        }
        // Children named by a relative path (`use grid::Grid;`, `pub use ball::Ball;`).
        for child in mods.iter().filter(|c| c.starts_with(m.as_str()) && c.as_str() != m.as_str()) {
            let tail = child[m.len()..].trim_start_matches("::");
            if tail.contains("::") {
                continue;
            }
            for seg in paths_after(&text, &format!("{tail}::")) {
                let mut full = vec![tail.to_string()];
                full.extend(seg);
                uses.extend(resolve(&mods, &here, &full));
            }
        }
        uses.remove(m);
        g.insert(m.clone(), uses);
    }
    g
}

/// The strongly connected components with more than one module (Tarjan).
fn cycles(g: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct T<'a> {
        g: &'a BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on: BTreeSet<&'a str>,
        out: Vec<Vec<String>>,
    }
    fn visit<'a>(t: &mut T<'a>, v: &'a str) {
        let n = t.index.len();
        t.index.insert(v, n);
        t.low.insert(v, n);
        t.stack.push(v);
        t.on.insert(v);
        let g = t.g;
        for w in g.get(v).into_iter().flatten() {
            let w = w.as_str();
            if !t.index.contains_key(w) {
                visit(t, w);
                let lw = t.low[w];
                let lv = t.low.get_mut(v).expect("visited");
                *lv = (*lv).min(lw);
            } else if t.on.contains(w) {
                let iw = t.index[w];
                let lv = t.low.get_mut(v).expect("visited");
                *lv = (*lv).min(iw);
            }
        }
        if t.low[v] == t.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = t.stack.pop().expect("on the stack");
                t.on.remove(w);
                comp.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                t.out.push(comp);
            }
        }
    }
    let mut t =
        T { g, index: BTreeMap::new(), low: BTreeMap::new(), stack: Vec::new(), on: BTreeSet::new(), out: Vec::new() };
    for v in g.keys() {
        if !t.index.contains_key(v.as_str()) {
            visit(&mut t, v);
        }
    }
    t.out
}

#[test]
fn no_module_imports_a_module_that_imports_it_back() {
    let files = graph();
    assert!(files.len() > 20, "the source tree was read ({} modules)", files.len());
    // The test itself can fail: a known use must be seen.
    assert!(files["sim"].contains("breakage::commit"), "sim uses breakage::commit");
    let c = cycles(&files);
    assert!(c.is_empty(), "import cycles between files: {c:?}");
    let top = |m: &str| m.split("::").next().unwrap_or("").to_string();
    let mut tops: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (m, uses) in &files {
        if m.is_empty() {
            continue;
        }
        let e = tops.entry(top(m)).or_default();
        e.extend(uses.iter().map(|u| top(u)).filter(|u| *u != top(m) && !u.is_empty()));
    }
    for (m, uses) in &tops {
        println!("{m} -> {}", uses.iter().cloned().collect::<Vec<_>>().join(" "));
    }
    let c = cycles(&tops);
    assert!(c.is_empty(), "import cycles between top-level modules: {c:?}");
}

#[test]
fn a_cycle_is_found() {
    let mut g = BTreeMap::new();
    g.insert("a".to_string(), BTreeSet::from(["b".to_string()]));
    g.insert("b".to_string(), BTreeSet::from(["c".to_string()]));
    g.insert("c".to_string(), BTreeSet::from(["a".to_string()]));
    g.insert("d".to_string(), BTreeSet::from(["a".to_string()]));
    let c = cycles(&g);
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].len(), 3);
}
