//! The module graph stays a stack: no import cycle between the top-level modules of `src/`
//! (`src/X.rs` or `src/X/`), none between the files of one folder (`tiling/plan.rs` and the
//! steps it drives, `cli/colorize.rs` and `cli/tiles.rs` were two), and no arrow pointing up
//! the layers the style guide names: cli -> pipeline -> tiling -> engine (fusion, colorize) ->
//! correction -> projection -> geometry/io.
//!
//! The graph is read from the source text: every `crate::X` path (`use crate::X::..`,
//! `crate::X::f(..)`, `use crate::{X, Y::..}`) and, inside a folder, every `super::x` naming a
//! sibling file. Comments, string literals and `#[cfg(test)]` modules are left out: a test may
//! use the synthetic scenes or a file format of any layer.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Every top-level module of the library, by layer, top first. An arrow may point down or
/// within a layer, never up. Modules the style guide does not name sit where their imports put
/// them: the SfM stage and the synthetic scenes use the projection and the registration; the
/// registration and the preprocessing use only geometry and io; `correction_params` and
/// `sfm_support` are leaves that the projection, the correction and SfM all read.
const LAYERS: &[(&str, &[&str])] = &[
    ("C ABI (top of the stack)", &["ffi"]),
    ("pipeline", &["pipeline"]),
    ("tiling, SfM, texture and the synthetic scenes", &["tiling", "sfm", "texture", "synthetic"]),
    ("engine", &["fusion", "colorize"]),
    ("correction", &["correction"]),
    ("projection, registration, preprocessing and rendering", &["projection", "registration", "preprocess", "render"]),
    (
        "geometry and io",
        &["camera", "cloud", "transform", "neighbors", "normals", "io", "error", "correction_params", "sfm_support"],
    ),
];

/// The text that is code: comments, string and char literals blanked (lengths kept), and each
/// `#[cfg(test)]` item (its braces matched) left out.
fn code_only(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if c == b'/' && b.get(i + 1) == Some(&b'*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
                    depth += 1;
                    i += 2;
                } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if c == b'r' && (b.get(i + 1) == Some(&b'"') || b.get(i + 1) == Some(&b'#')) && !ident_before(b, i) {
            // A raw string r"..", r#".."#: up to the quote followed by as many hashes.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&b'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&b'"') {
                out.push(c);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= b.len() {
                    break;
                }
                if b[j] == b'"' && (0..hashes).all(|k| b.get(j + 1 + k) == Some(&b'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            out.push(b' ');
            i = j;
        } else if c == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push(b' ');
        } else if c == b'\'' {
            // A char literal ('x', '\n', '\u{..}'), or a lifetime, which stays.
            if b.get(i + 1) == Some(&b'\\') {
                let mut j = i + 2;
                while j < b.len() && b[j] != b'\'' {
                    j += 1;
                }
                i = j + 1;
                out.push(b' ');
            } else if b.get(i + 2) == Some(&b'\'') {
                i += 3;
                out.push(b' ');
            } else if let Some(len) = std::str::from_utf8(&b[i + 1..]).ok().and_then(|rest| {
                let ch = rest.chars().next()?;
                (rest[ch.len_utf8()..].starts_with('\'')).then_some(ch.len_utf8())
            }) {
                i += len + 2;
                out.push(b' ');
            } else {
                out.push(c);
                i += 1;
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    let code = String::from_utf8(out).expect("blanking keeps UTF-8");
    strip_test_items(&code)
}

fn ident_before(b: &[u8], i: usize) -> bool {
    i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')
}

/// `code` without the items marked `#[cfg(test)]` (a `mod tests { .. }`, a `use`, a function).
fn strip_test_items(code: &str) -> String {
    let mut out = String::new();
    let mut rest = code;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let item = &rest[at..];
        // The item ends at its first `;` outside braces, or where its first brace closes.
        let mut depth = 0usize;
        let mut end = item.len();
        for (k, ch) in item.char_indices() {
            match ch {
                '{' => depth += 1,
                '}' => {
                    depth = depth.saturating_sub(1);
                    if depth == 0 {
                        end = k + 1;
                        break;
                    }
                }
                ';' if depth == 0 => {
                    end = k + 1;
                    break;
                }
                _ => {}
            }
        }
        rest = &item[end..];
    }
    out.push_str(rest);
    out
}

/// The first segment of every path that starts with `prefix` (`crate::` or `super::`), with
/// the groups `prefix{a, b::c, d::{e}}` giving a, b and d. `prefix` must not follow an
/// identifier character or `$` (`$crate::` in macros, `foo_crate::`).
fn first_segments(code: &str, prefix: &str) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let b = code.as_bytes();
    let mut from = 0;
    while let Some(k) = code[from..].find(prefix) {
        let at = from + k;
        from = at + prefix.len();
        if at > 0 && (b[at - 1].is_ascii_alphanumeric() || b[at - 1] == b'_' || b[at - 1] == b'$') {
            continue;
        }
        let rest = &code[from..];
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0usize;
            let mut start_of_item = true;
            let mut name = String::new();
            for ch in group.chars() {
                let ident = ch.is_alphanumeric() || ch == '_';
                if depth == 0 && start_of_item && ident {
                    name.push(ch);
                    continue;
                }
                if !name.is_empty() {
                    found.insert(std::mem::take(&mut name));
                    start_of_item = false;
                }
                match ch {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => start_of_item = true,
                    _ => {}
                }
            }
        } else {
            let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            if !name.is_empty() {
                found.insert(name);
            }
        }
    }
    found
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs")
            && !p.file_stem().is_some_and(|s| s.to_string_lossy().ends_with("_tests"))
        {
            // `x_tests.rs` holds the `#[cfg(test)]` module of `x.rs` (tests may use any layer).
            out.push(p);
        }
    }
}

/// Edges of a graph, each with the files that make it.
type Graph = BTreeMap<String, BTreeMap<String, BTreeSet<String>>>;

/// Every cycle of `graph`: its strongly connected components of more than one node (Tarjan).
fn cycles(graph: &Graph) -> Vec<Vec<String>> {
    struct State<'a> {
        graph: &'a Graph,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on_stack: BTreeSet<&'a str>,
        found: Vec<Vec<String>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a str) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        s.on_stack.insert(v);
        for w in s.graph.get(v).into_iter().flat_map(|e| e.keys()) {
            if !s.index.contains_key(w.as_str()) {
                visit(s, w);
                let lw = s.low[w.as_str()];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.on_stack.contains(w.as_str()) {
                let iw = s.index[w.as_str()];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut component = Vec::new();
            loop {
                let w = s.stack.pop().unwrap();
                s.on_stack.remove(w);
                component.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if component.len() > 1 {
                component.sort();
                s.found.push(component);
            }
        }
    }
    let mut s = State {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        found: Vec::new(),
    };
    for v in graph.keys() {
        if !s.index.contains_key(v.as_str()) {
            visit(&mut s, v);
        }
    }
    s.found
}

/// Each cycle with the edges inside it and the files that make each edge.
fn describe(graph: &Graph, found: &[Vec<String>]) -> String {
    let mut text = String::new();
    for component in found {
        text.push_str(&format!("cycle among {}:\n", component.join(", ")));
        for a in component {
            for (b, files) in graph.get(a).into_iter().flatten() {
                if component.contains(b) {
                    let files: Vec<_> = files.iter().cloned().collect();
                    text.push_str(&format!("  {a} -> {b} (in {})\n", files.join(", ")));
                }
            }
        }
    }
    text
}

struct Source {
    /// Relative to `src/`, with `/`.
    rel: String,
    code: String,
}

fn sources(src: &Path) -> Vec<Source> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files
        .into_iter()
        .map(|p| Source {
            rel: p.strip_prefix(src).unwrap().to_string_lossy().replace('\\', "/"),
            code: code_only(&std::fs::read_to_string(&p).unwrap()),
        })
        .collect()
}

/// The library's top-level module graph: `src/X.rs` and `src/X/**` are module X. The roots
/// (`lib.rs`, `main.rs`) and the command-line tool (`cli/`, part of the binary, which reaches
/// the library as `photofuse::`) are above everything and left out.
fn top_level_graph(sources: &[Source]) -> Graph {
    let mut graph = Graph::new();
    for s in sources {
        let top = s.rel.split('/').next().unwrap().trim_end_matches(".rs").to_string();
        if ["lib", "main", "cli"].contains(&top.as_str()) {
            continue;
        }
        let depth = s.rel.matches('/').count() + usize::from(!s.rel.ends_with("mod.rs"));
        // `super::` from a top-level file, `super::super::` from a file in a folder, .. is the root.
        let root_super = "super::".repeat(depth);
        let mut named = first_segments(&s.code, "crate::");
        if depth > 0 {
            named.extend(first_segments(&s.code, &root_super));
        }
        let node = graph.entry(top.clone()).or_default();
        for name in named {
            if name != top && name != "self" && name != "super" {
                node.entry(name).or_default().insert(s.rel.clone());
            }
        }
    }
    graph
}

/// Per folder, the graph between its files (`mod.rs` left out: it declares the others), from
/// `super::x` and `crate::folder::x` naming a sibling file.
fn file_graph(sources: &[Source]) -> Graph {
    let mut siblings: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for s in sources {
        if let Some((dir, file)) = s.rel.rsplit_once('/')
            && file != "mod.rs"
        {
            siblings.entry(dir.to_string()).or_default().insert(file.trim_end_matches(".rs").to_string());
        }
    }
    let mut graph = Graph::new();
    for s in sources {
        let Some((dir, file)) = s.rel.rsplit_once('/') else { continue };
        if file == "mod.rs" {
            continue;
        }
        let me = file.trim_end_matches(".rs");
        let mut named = first_segments(&s.code, "super::");
        named.extend(first_segments(&s.code, &format!("crate::{}::", dir.replace('/', "::"))));
        let node = graph.entry(format!("{dir}/{me}")).or_default();
        for name in named {
            if name != me && siblings[dir].contains(&name) {
                node.entry(format!("{dir}/{name}")).or_default().insert(s.rel.clone());
            }
        }
    }
    graph
}

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

#[test]
fn no_import_cycle_between_top_level_modules() {
    let graph = top_level_graph(&sources(&src_dir()));
    // The reader sees the edges it must (a guard against a parser that finds nothing).
    for (a, b) in [("pipeline", "tiling"), ("fusion", "correction"), ("correction", "projection"), ("io", "camera")] {
        assert!(graph.get(a).is_some_and(|e| e.contains_key(b)), "the reader missed {a} -> {b}");
    }
    let found = cycles(&graph);
    assert!(found.is_empty(), "import cycles between top-level modules of src/:\n{}", describe(&graph, &found));
}

#[test]
fn no_import_cycle_between_the_files_of_a_folder() {
    let graph = file_graph(&sources(&src_dir()));
    for (a, b) in [("tiling/plan", "tiling/fit"), ("cli/colorize", "cli/tiles"), ("cli/tiles", "cli/inputs")] {
        assert!(graph.get(a).is_some_and(|e| e.contains_key(b)), "the reader missed {a} -> {b}");
    }
    let found = cycles(&graph);
    assert!(found.is_empty(), "import cycles between the files of a folder of src/:\n{}", describe(&graph, &found));
}

#[test]
fn no_arrow_points_up_the_layers() {
    let graph = top_level_graph(&sources(&src_dir()));
    let layer_of: BTreeMap<&str, usize> =
        LAYERS.iter().enumerate().flat_map(|(k, (_, modules))| modules.iter().map(move |m| (*m, k))).collect();
    let mut problems = Vec::new();
    let mut modules: BTreeSet<String> = graph.keys().cloned().collect();
    for entry in std::fs::read_dir(src_dir()).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().trim_end_matches(".rs").to_string();
        if !["lib", "main", "cli"].contains(&name.as_str()) {
            modules.insert(name);
        }
    }
    for m in &modules {
        if !layer_of.contains_key(m.as_str()) {
            problems.push(format!("src/{m} is in no layer: add it to LAYERS in tests/module_layers.rs"));
        }
    }
    for (a, edges) in &graph {
        for (b, files) in edges {
            let (Some(&la), Some(&lb)) = (layer_of.get(a.as_str()), layer_of.get(b.as_str())) else { continue };
            if lb < la {
                let files: Vec<_> = files.iter().cloned().collect();
                problems.push(format!(
                    "{a} ({}) -> {b} ({}) points up, in {}",
                    LAYERS[la].0,
                    LAYERS[lb].0,
                    files.join(", ")
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The reader on known text: comments, strings and test modules do not count; groups,
/// nested groups and `super::` chains do.
#[test]
fn the_reader_finds_paths_in_code_only() {
    let text = r##"
        use crate::{camera::CameraSet, io::{ply, text}, error};
        // use crate::commented;
        /* crate::blocked /* nested */ crate::still_blocked */
        let s = "crate::in_a_string"; let r = r#"crate::in_a_raw "string""#;
        let c = '"'; let l: &'static str = crate::fusion::NAME;
        macro_rules! m { () => { $crate::macro_path } }
        #[cfg(test)]
        mod tests { use crate::synthetic::Rng; fn f() { let x = { 1 }; } }
        fn after() { crate::projection::f() }
    "##;
    let code = code_only(text);
    let found: Vec<_> = first_segments(&code, "crate::").into_iter().collect();
    assert_eq!(found, ["camera", "error", "fusion", "io", "projection"]);
    let graph =
        top_level_graph(&[Source { rel: "tiling/x.rs".into(), code: code_only("use super::super::normals::N;") }]);
    assert!(graph["tiling"].contains_key("normals"));
    // A cycle is found and named with its files.
    let mut g = Graph::new();
    g.entry("a".into()).or_default().entry("b".into()).or_default().insert("a.rs".into());
    g.entry("b".into()).or_default().entry("a".into()).or_default().insert("b/x.rs".into());
    g.entry("b".into()).or_default().entry("c".into()).or_default().insert("b/y.rs".into());
    let found = cycles(&g);
    assert_eq!(found, vec![vec!["a".to_string(), "b".to_string()]]);
    let text = describe(&g, &found);
    assert!(
        text.contains("a -> b (in a.rs)") && text.contains("b -> a (in b/x.rs)") && !text.contains("-> c"),
        "{text}"
    );
}
