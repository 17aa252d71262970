//! The crate's module layering, checked from the source text.
//!
//! Every file of the library (`src/`, without the binary's `main.rs` and
//! `cli/`) is read, its comments, strings and `#[cfg(test)]` items dropped,
//! and each path it names is resolved to the file that defines the module:
//! `use` trees (`use super::{a, b::C}`, `use crate::x::*`, `use child::Y`)
//! and paths in code (`super::detect::DERIVATIVE_FACTOR`,
//! `crate::features::keypoint_filter::run_by_image_border`,
//! `scale_space::build_with`). A file depends on the module of the longest
//! prefix of the path that is a file, so naming an item a parent `mod.rs`
//! defines or re-exports is a dependency on that `mod.rs`. A `pub use`
//! re-export is the module's public face, not a dependency, unless the
//! file also uses the name itself. Module declarations (`mod x;`) are not
//! dependencies.
//!
//! The checks:
//! 1. the files of `src/features/` form no cycle (a folder's `mod.rs`
//!    included: no stage imports its orchestrator back);
//! 2. no file of `src/features/` names `crate::parity`;
//! 3. the stage files of `src/vocab/` form no cycle (`lloyd` ↔ `yinyang`),
//!    the folder's `mod.rs` aside;
//! 4. `bag` does not import `dataset` (`ImageSource` lives in `source`).
//!
//! `cargo test --test layering -- --nocapture` prints the dependency
//! listing the checks ran on, and every cycle left in the rest of the
//! crate.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A module path below the crate root (`["features", "orb", "detect"]`).
type ModPath = Vec<String>;

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Ident(String),
    /// `::`
    Path,
    Punct(char),
}

/// The tokens of `src`, without comments, strings, char literals,
/// lifetimes and numbers.
fn tokens(src: &str) -> Vec<Tok> {
    let c: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        let ch = c[i];
        if ch == '/' && c.get(i + 1) == Some(&'/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && c.get(i + 1) == Some(&'*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if ch == 'r' && matches!(c.get(i + 1), Some('"') | Some('#')) && {
            let mut j = i + 1;
            while c.get(j) == Some(&'#') {
                j += 1;
            }
            c.get(j) == Some(&'"')
        } {
            let mut hashes = 0;
            i += 1;
            while c[i] == '#' {
                hashes += 1;
                i += 1;
            }
            i += 1;
            loop {
                if i >= c.len() {
                    break;
                }
                if c[i] == '"' && (0..hashes).all(|h| c.get(i + 1 + h) == Some(&'#')) {
                    i += 1 + hashes;
                    break;
                }
                i += 1;
            }
        } else if ch == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
        } else if ch == '\'' {
            // A char literal ('x', '\n', '\u{..}') or a lifetime ('a).
            if c.get(i + 1) == Some(&'\\') {
                i += 3;
                while i < c.len() && c[i] != '\'' {
                    i += 1;
                }
                i += 1;
            } else if c.get(i + 2) == Some(&'\'') {
                i += 3;
            } else {
                i += 1;
                while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                    i += 1;
                }
            }
        } else if ch.is_ascii_digit() {
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_' || c[i] == '.') {
                // Stop before a range (`0..n`) or a method call on a literal.
                if c[i] == '.' && !c.get(i + 1).is_some_and(|d| d.is_ascii_digit()) {
                    break;
                }
                i += 1;
            }
        } else if ch.is_alphabetic() || ch == '_' {
            let s = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            let word: String = c[s..i].iter().collect();
            // `r#type` is the identifier `type`.
            if word == "r" && c.get(i) == Some(&'#') {
                i += 1;
                continue;
            }
            out.push(Tok::Ident(word));
        } else if ch == ':' && c.get(i + 1) == Some(&':') {
            out.push(Tok::Path);
            i += 2;
        } else {
            if !ch.is_whitespace() {
                out.push(Tok::Punct(ch));
            }
            i += 1;
        }
    }
    out
}

fn is(t: Option<&Tok>, p: char) -> bool {
    t == Some(&Tok::Punct(p))
}

fn ident(t: Option<&Tok>) -> Option<&str> {
    match t {
        Some(Tok::Ident(s)) => Some(s),
        _ => None,
    }
}

/// The index after the balanced group opening at `i` (`open` at `t[i]`).
fn skip_group(t: &[Tok], mut i: usize, open: char, close: char) -> usize {
    let mut depth = 0usize;
    while i < t.len() {
        if is(t.get(i), open) {
            depth += 1;
        } else if is(t.get(i), close) {
            depth -= 1;
            if depth == 0 {
                return i + 1;
            }
        }
        i += 1;
    }
    i
}

/// The tokens with every `#[cfg(test)]` item removed (and `#[cfg(...)]`
/// attributes naming `test` without `not`).
fn without_tests(t: Vec<Tok>) -> Vec<Tok> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < t.len() {
        if is(t.get(i), '#') && is(t.get(i + 1), '[') {
            let end = skip_group(&t, i + 1, '[', ']');
            let attr = &t[i + 2..end - 1];
            let cfg = ident(attr.first()) == Some("cfg");
            let names = |w: &str| attr.iter().any(|x| ident(Some(x)) == Some(w));
            if cfg && names("test") && !names("not") {
                // Skip further attributes, then the item: to its `;` or
                // through its first brace group.
                let mut j = end;
                while is(t.get(j), '#') && is(t.get(j + 1), '[') {
                    j = skip_group(&t, j + 1, '[', ']');
                }
                while j < t.len() && !is(t.get(j), ';') && !is(t.get(j), '{') {
                    j += 1;
                }
                i = if is(t.get(j), '{') {
                    skip_group(&t, j, '{', '}')
                } else {
                    j + 1
                };
                continue;
            }
            out.extend_from_slice(&t[i..end]);
            i = end;
            continue;
        }
        out.push(t[i].clone());
        i += 1;
    }
    out
}

/// One path a file names: its segments, whether a `pub use` re-exports it
/// (with the name it is re-exported as), and whether it is a glob.
#[derive(Debug)]
struct Named {
    /// Module of the scope the path appears in (the file's, or an inline
    /// module's inside it).
    scope: ModPath,
    segments: Vec<String>,
    reexport_as: Option<String>,
}

/// Expands the use tree at `t[i..]` with `prefix`; returns the index after it.
fn use_tree(
    t: &[Tok],
    mut i: usize,
    prefix: Vec<String>,
    out: &mut Vec<(Vec<String>, String)>,
) -> usize {
    let mut path = prefix;
    loop {
        match t.get(i) {
            Some(Tok::Ident(s)) => {
                path.push(s.clone());
                i += 1;
                if t.get(i) == Some(&Tok::Path) {
                    i += 1;
                    continue;
                }
                let mut alias = path.last().cloned().unwrap_or_default();
                if ident(t.get(i)) == Some("as") {
                    alias = ident(t.get(i + 1)).unwrap_or("_").to_string();
                    i += 2;
                }
                if alias == "self" {
                    path.pop();
                    alias = path.last().cloned().unwrap_or_default();
                }
                out.push((path, alias));
                return i;
            }
            Some(Tok::Punct('*')) => {
                out.push((path, "*".to_string()));
                return i + 1;
            }
            Some(Tok::Punct('{')) => {
                i += 1;
                while i < t.len() && !is(t.get(i), '}') {
                    i = use_tree(t, i, path.clone(), out);
                    if is(t.get(i), ',') {
                        i += 1;
                    }
                }
                return i + 1;
            }
            _ => return i,
        }
    }
}

/// What a file declares and names.
struct Scan {
    /// Child modules declared with `mod x;` or `mod x { … }`.
    children: BTreeSet<String>,
    named: Vec<Named>,
    /// Identifiers used outside `use` items.
    words: BTreeSet<String>,
    /// `use` aliases: name → (scope, segments) as written.
    aliases: Vec<(ModPath, String, Vec<String>)>,
}

fn scan(module: &ModPath, src: &str) -> Scan {
    let t = without_tests(tokens(src));
    let mut s = Scan {
        children: BTreeSet::new(),
        named: Vec::new(),
        words: BTreeSet::new(),
        aliases: Vec::new(),
    };
    // Inline modules open at a brace depth: (depth, name).
    let mut inline: Vec<(usize, String)> = Vec::new();
    let mut depth = 0usize;
    let mut i = 0;
    let scope = |inline: &[(usize, String)]| {
        let mut m = module.clone();
        m.extend(inline.iter().map(|(_, n)| n.clone()));
        m
    };
    while i < t.len() {
        match &t[i] {
            Tok::Punct('{') => {
                depth += 1;
                i += 1;
            }
            Tok::Punct('}') => {
                if inline.last().is_some_and(|(d, _)| *d == depth) {
                    inline.pop();
                }
                depth = depth.saturating_sub(1);
                i += 1;
            }
            Tok::Ident(w) if w == "mod" => {
                let Some(name) = ident(t.get(i + 1)) else {
                    i += 1;
                    continue;
                };
                if inline.is_empty() {
                    s.children.insert(name.to_string());
                }
                if is(t.get(i + 2), '{') {
                    depth += 1;
                    inline.push((depth, name.to_string()));
                }
                i += 3;
            }
            Tok::Ident(w) if w == "use" => {
                // `pub use` or `pub(crate) use`: a re-export.
                let public = (i >= 1 && ident(t.get(i - 1)) == Some("pub"))
                    || (i >= 4 && is(t.get(i - 1), ')') && ident(t.get(i - 4)) == Some("pub"));
                let mut paths = Vec::new();
                let end = use_tree(&t, i + 1, Vec::new(), &mut paths);
                let here = scope(&inline);
                for (segments, alias) in paths {
                    if alias != "*" {
                        s.aliases
                            .push((here.clone(), alias.clone(), segments.clone()));
                    }
                    s.named.push(Named {
                        scope: here.clone(),
                        segments,
                        reexport_as: public.then_some(alias),
                    });
                }
                i = end;
            }
            Tok::Ident(w) => {
                s.words.insert(w.clone());
                let starts = i == 0 || t[i - 1] != Tok::Path;
                if starts && t.get(i + 1) == Some(&Tok::Path) {
                    let mut segments = vec![w.clone()];
                    let mut j = i + 1;
                    while t.get(j) == Some(&Tok::Path) {
                        match ident(t.get(j + 1)) {
                            Some(n) => segments.push(n.to_string()),
                            None => break,
                        }
                        j += 2;
                    }
                    s.named.push(Named {
                        scope: scope(&inline),
                        segments,
                        reexport_as: None,
                    });
                }
                i += 1;
            }
            _ => i += 1,
        }
    }
    s
}

/// The library's modules: module path → file (relative to `src/`).
fn library_files(src: &Path) -> BTreeMap<ModPath, PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut files = Vec::new();
    walk(src, &mut files);
    let mut out = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(src).unwrap().to_path_buf();
        let mut parts: Vec<String> = rel
            .iter()
            .map(|c| c.to_string_lossy().into_owned())
            .collect();
        if parts[0] == "main.rs" || parts[0] == "cli" {
            continue;
        }
        let last = parts.pop().unwrap();
        match last.as_str() {
            "lib.rs" | "mod.rs" => {}
            name => parts.push(name.trim_end_matches(".rs").to_string()),
        }
        out.insert(parts, rel);
    }
    out
}

/// The dependency graph: module → the modules (files) it depends on.
type Graph = BTreeMap<ModPath, BTreeSet<ModPath>>;

/// Builds the graph of `sources` (module path → source text).
fn graph(sources: &BTreeMap<ModPath, String>) -> Graph {
    let scans: BTreeMap<&ModPath, Scan> = sources.iter().map(|(m, s)| (m, scan(m, s))).collect();
    // The file of the longest prefix of `path` that is a module.
    let file_of = |path: &[String]| -> Option<ModPath> {
        (0..=path.len())
            .rev()
            .map(|n| path[..n].to_vec())
            .find(|p| sources.contains_key(p))
    };
    let mut g = Graph::new();
    for (module, s) in &scans {
        let deps = g.entry((*module).clone()).or_default();
        // Resolves `segments` written in `scope` to an absolute path.
        let resolve = |scope: &ModPath, segments: &[String], depth: usize| -> Option<Vec<String>> {
            fn go(
                s: &Scan,
                module: &ModPath,
                scope: &ModPath,
                segments: &[String],
                depth: usize,
            ) -> Option<Vec<String>> {
                if depth > 8 || segments.is_empty() {
                    return None;
                }
                let mut base = match segments[0].as_str() {
                    "crate" => Vec::new(),
                    "self" => scope.clone(),
                    "super" => {
                        let mut b = scope.clone();
                        b.pop()?;
                        b
                    }
                    first => {
                        // A child module declared here, or a name imported
                        // into this scope; anything else is another crate
                        // or a local item.
                        if scope == module && s.children.contains(first) {
                            let mut c = scope.clone();
                            c.push(first.to_string());
                            c
                        } else if let Some((_, _, target)) = s
                            .aliases
                            .iter()
                            .find(|(sc, alias, _)| sc == scope && alias == first)
                        {
                            let mut abs = go(s, module, scope, target, depth + 1)?;
                            abs.extend(segments[1..].iter().cloned());
                            return Some(abs);
                        } else {
                            return None;
                        }
                    }
                };
                let mut rest = &segments[1..];
                while rest.first().is_some_and(|r| r == "super") {
                    base.pop()?;
                    rest = &rest[1..];
                }
                base.extend(rest.iter().cloned());
                Some(base)
            }
            go(s, module, scope, segments, depth)
        };
        for n in &s.named {
            if let Some(alias) = &n.reexport_as {
                if !s.words.contains(alias) {
                    continue;
                }
            }
            let Some(abs) = resolve(&n.scope, &n.segments, 0) else {
                continue;
            };
            if let Some(f) = file_of(&abs) {
                if &f != *module {
                    deps.insert(f);
                }
            }
        }
    }
    g
}

/// The strongly connected components of `g` restricted to `keep` with more
/// than one module (Tarjan), each sorted.
fn cycles(g: &Graph, keep: impl Fn(&ModPath) -> bool) -> Vec<Vec<ModPath>> {
    struct T<'a> {
        g: &'a Graph,
        index: BTreeMap<&'a ModPath, usize>,
        low: BTreeMap<&'a ModPath, usize>,
        stack: Vec<&'a ModPath>,
        on: BTreeSet<&'a ModPath>,
        out: Vec<Vec<ModPath>>,
    }
    fn visit<'a>(t: &mut T<'a>, v: &'a ModPath, keep: &dyn Fn(&ModPath) -> bool) {
        let n = t.index.len();
        t.index.insert(v, n);
        t.low.insert(v, n);
        t.stack.push(v);
        t.on.insert(v);
        for w in t.g[v].iter().filter(|w| keep(w) && t.g.contains_key(*w)) {
            let w = t.g.get_key_value(w).unwrap().0;
            if !t.index.contains_key(w) {
                visit(t, w, keep);
                let lw = t.low[w];
                let lv = t.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if t.on.contains(w) {
                let iw = t.index[w];
                let lv = t.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if t.low[v] == t.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = t.stack.pop().unwrap();
                t.on.remove(w);
                comp.push(w.clone());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                t.out.push(comp);
            }
        }
    }
    let mut t = T {
        g,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in g.keys().filter(|v| keep(v)) {
        if !t.index.contains_key(v) {
            visit(&mut t, v, &keep);
        }
    }
    t.out.sort();
    t.out
}

fn show(m: &ModPath) -> String {
    if m.is_empty() {
        "crate".to_string()
    } else {
        m.join("::")
    }
}

fn under<'a>(prefix: &'a [&'a str]) -> impl Fn(&ModPath) -> bool + 'a {
    move |m: &ModPath| m.len() >= prefix.len() && m.iter().zip(prefix).all(|(a, b)| a == b)
}

fn crate_graph() -> Graph {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let sources: BTreeMap<ModPath, String> = library_files(&src)
        .into_iter()
        .map(|(m, f)| (m, std::fs::read_to_string(src.join(f)).unwrap()))
        .collect();
    graph(&sources)
}

fn listing(g: &Graph, keep: &dyn Fn(&ModPath) -> bool) -> String {
    let mut out = String::new();
    for (m, deps) in g.iter().filter(|(m, _)| keep(m)) {
        let inside: Vec<String> = deps.iter().filter(|d| keep(d)).map(show).collect();
        let outside: Vec<String> = deps.iter().filter(|d| !keep(d)).map(show).collect();
        out.push_str(&format!(
            "{:<34} -> {}{}\n",
            show(m),
            if inside.is_empty() {
                "(leaf)".to_string()
            } else {
                inside.join(", ")
            },
            if outside.is_empty() {
                String::new()
            } else {
                format!("  [outside: {}]", outside.join(", "))
            }
        ));
    }
    out
}

/// The modules that `from` accepts and that import a module `to` accepts.
fn importers(
    g: &Graph,
    from: &dyn Fn(&ModPath) -> bool,
    to: &dyn Fn(&ModPath) -> bool,
) -> Vec<String> {
    g.iter()
        .filter(|(m, deps)| from(m) && deps.iter().any(to))
        .map(|(m, _)| show(m))
        .collect()
}

#[test]
fn features_form_no_cycle_and_do_not_import_parity() {
    let g = crate_graph();
    let features = under(&["features"]);
    println!("Module dependencies inside features/ (file -> files it imports):");
    print!("{}", listing(&g, &features));
    assert!(g.len() > 60, "found {} modules only", g.len());
    assert!(g.keys().filter(|m| features(m)).count() >= 40);
    let found = cycles(&g, &features);
    assert!(
        found.is_empty(),
        "import cycles inside features/: {:?}",
        found
            .iter()
            .map(|c| c.iter().map(show).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    );
    let up = importers(&g, &features, &under(&["parity"]));
    assert!(up.is_empty(), "features files importing parity: {up:?}");
    // Nothing in features imports the registry back.
    let registry = vec!["features".to_string(), "registry".to_string()];
    let back = importers(&g, &features, &|m| *m == registry);
    assert!(
        back.is_empty(),
        "features files importing the registry: {back:?}"
    );
    // And the detector registry does import every detector (the resolver sees it).
    let reg = &g[&registry];
    for d in ["orb", "brisk", "akaze", "sift", "surf", "fast", "agast"] {
        assert!(
            reg.contains(&vec!["features".to_string(), d.to_string()]),
            "{d}"
        );
    }
    let params = vec!["features".to_string(), "params".to_string()];
    assert!(g[&params].iter().all(|d| !features(d)), "params is a leaf");
}

#[test]
fn vocab_stages_and_bag_are_untied() {
    let g = crate_graph();
    let vocab = under(&["vocab"]);
    println!("Module dependencies inside vocab/:");
    print!("{}", listing(&g, &vocab));
    let stages = |m: &ModPath| vocab(m) && m.len() > 1;
    let found = cycles(&g, stages);
    assert!(
        found.is_empty(),
        "cycles between vocab's stage files: {found:?}"
    );
    let bag = under(&["bag"]);
    println!("Module dependencies of bag/:");
    print!("{}", listing(&g, &bag));
    let into = importers(&g, &bag, &under(&["dataset"]));
    assert!(into.is_empty(), "bag files importing dataset: {into:?}");
    assert!(
        g[&vec!["bag".to_string(), "source".to_string()]].contains(&vec!["source".to_string()]),
        "bag::source implements crate::source::ImageSource"
    );
    println!("Cycles left in the rest of the crate (each a set of files):");
    for c in cycles(&g, |_| true) {
        println!("  {}", c.iter().map(show).collect::<Vec<_>>().join(", "));
    }
}

/// The checks would see a cycle: the resolver on planted sources.
#[test]
fn the_resolver_finds_planted_cycles_and_ignores_what_is_no_dependency() {
    let m = |p: &str| -> ModPath {
        p.split("::")
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect()
    };
    let sources: BTreeMap<ModPath, String> = [
        ("", "mod a; pub mod b; pub use a::Thing; // a re-export only\n"),
        ("a", "pub(crate) mod stage;\nuse stage::Level;\npub struct Thing;\n#[cfg(test)]\nmod tests { use crate::b::Z; }\n"),
        ("a::stage", "use super::{Thing as T};\npub struct Level;\nfn f() { let s = \"crate::b::X\"; }\n"),
        ("b", "/// [`crate::a`]\npub struct Z;\nmod inner { fn g() { super::super::a::stage::f(); } }\nfn h() -> u8 { b'x'; 'y'; 0 }\n"),
    ]
    .into_iter()
    .map(|(p, s)| (m(p), s.to_string()))
    .collect();
    let g = graph(&sources);
    assert_eq!(
        g[&m("")],
        BTreeSet::new(),
        "a pub use alone is no dependency"
    );
    assert_eq!(g[&m("a")], [m("a::stage")].into_iter().collect());
    assert_eq!(g[&m("a::stage")], [m("a")].into_iter().collect());
    assert_eq!(
        g[&m("b")],
        [m("a::stage")].into_iter().collect(),
        "inline module's super"
    );
    assert_eq!(cycles(&g, |_| true), vec![vec![m("a"), m("a::stage")]]);
    assert!(cycles(&g, |p| p != &m("a")).is_empty());
}
