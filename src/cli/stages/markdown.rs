//! The Markdown of the module docs as HTML, for the walk-through pages.
//!
//! A small CommonMark subset, the one rustdoc renders in these docs:
//! - headings (`#` to `######`, shifted down two levels: the page's own
//!   `h1` and `h2` come first);
//! - paragraphs; bulleted (`-`, `*`) and numbered (`1.`) lists, nested by
//!   indentation, items continued on indented or lazy lines;
//! - fenced code blocks (in Rust blocks, rustdoc's hidden `# ` lines are
//!   dropped);
//! - pipe tables with a delimiter row (`|---|:---:|`), cells aligned as it
//!   says;
//! - inline: `code`, **strong**, *emphasis* and _emphasis_ (CommonMark's
//!   flanking rule, so `a * b` and `snake_case` stay as they are), links to
//!   web addresses, and intra-doc links (`` [`x`](path) ``, `` [`x`] ``)
//!   shown as their text.
//!
//! Everything else is text, HTML-escaped. The output is XHTML-compatible:
//! every element is closed (the page tests parse it as XML).

use std::fmt::Write as _;
use vpr::util::escape_markup as escape;

/// `text` (Markdown) as HTML.
pub fn to_html(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let mut r = Renderer::default();
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        let t = line.trim();
        if let Some(info) = t.strip_prefix("```") {
            r.close_blocks();
            let rust = info.is_empty() || info.split(',').any(|w| w.trim() == "rust");
            let mut code = Vec::new();
            i += 1;
            while i < lines.len() && !lines[i].trim_start().starts_with("```") {
                let l = lines[i];
                let hidden = l.trim_start().starts_with("# ") || l.trim() == "#";
                if !(rust && hidden) {
                    code.push(l);
                }
                i += 1;
            }
            let _ = writeln!(
                r.out,
                "<pre><code>{}</code></pre>",
                escape(&code.join("\n"))
            );
        } else if t.is_empty() {
            r.close_blocks();
        } else if let Some((level, title)) = heading(t) {
            r.close_blocks();
            let h = (level + 2).min(6);
            let _ = writeln!(r.out, "<h{h}>{}</h{h}>", inline(title));
        } else if t.starts_with('|') && lines.get(i + 1).and_then(|l| delimiter_row(l)).is_some() {
            r.close_blocks();
            let align = delimiter_row(lines[i + 1]).expect("checked");
            let mut rows = vec![cells(t)];
            i += 2;
            while i < lines.len() && lines[i].trim().starts_with('|') {
                rows.push(cells(lines[i].trim()));
                i += 1;
            }
            r.out.push_str(&table(&rows, &align));
            continue;
        } else if let Some((indent, tag, rest)) = list_item(line) {
            r.flush_para();
            r.item(indent, tag, rest);
        } else {
            // A paragraph line, or an indented or lazy continuation of
            // the open list item.
            r.text.push(t.to_string());
        }
        i += 1;
    }
    r.close_blocks();
    r.out
}

/// The open paragraph or item text, and the open lists.
#[derive(Default)]
struct Renderer {
    out: String,
    /// Lines of the open paragraph, or of the open list item.
    text: Vec<String>,
    /// Open lists, outermost first: (marker indent, `ul` or `ol`).
    lists: Vec<(usize, &'static str)>,
}

impl Renderer {
    /// Writes the open text as a paragraph, or into the open item.
    fn flush_para(&mut self) {
        if self.text.is_empty() {
            return;
        }
        let body = inline(&self.text.join(" "));
        self.text.clear();
        if self.lists.is_empty() {
            let _ = writeln!(self.out, "<p>{body}</p>");
        } else {
            self.out.push_str(&body);
        }
    }

    /// Closes lists (and their open items) down to `depth` lists.
    fn close_lists(&mut self, depth: usize) {
        while self.lists.len() > depth {
            self.flush_para();
            let (_, tag) = self.lists.pop().expect("non-empty");
            let _ = writeln!(self.out, "</li>\n</{tag}>");
        }
    }

    fn close_blocks(&mut self) {
        self.flush_para();
        self.close_lists(0);
    }

    /// A list item at `indent`: a sibling, a nested list or a new list.
    fn item(&mut self, indent: usize, tag: &'static str, rest: &str) {
        let deeper = self.lists.iter().take_while(|(i, _)| *i < indent).count();
        self.close_lists(self.lists.len().min(deeper + 1));
        match self.lists.last() {
            Some(&(i, t)) if i >= indent && t == tag => {
                self.out.push_str("</li>\n<li>");
            }
            Some(&(i, _)) if i >= indent => {
                // Another marker at the same depth starts a new list.
                self.close_lists(self.lists.len() - 1);
                self.open(indent, tag);
            }
            _ => self.open(indent, tag),
        }
        self.text.push(rest.to_string());
    }

    fn open(&mut self, indent: usize, tag: &'static str) {
        if !self.lists.is_empty() {
            self.out.push('\n');
        }
        let _ = write!(self.out, "<{tag}>\n<li>");
        self.lists.push((indent, tag));
    }
}

/// `(level, title)` of an ATX heading.
fn heading(t: &str) -> Option<(usize, &str)> {
    let level = t.chars().take_while(|&c| c == '#').count();
    if !(1..=6).contains(&level) {
        return None;
    }
    t[level..]
        .strip_prefix(' ')
        .map(|title| (level, title.trim()))
}

/// `(marker indent, tag, text)` of a list item line.
fn list_item(line: &str) -> Option<(usize, &'static str, &str)> {
    let indent = line.len() - line.trim_start().len();
    let t = line.trim_start();
    if let Some(r) = t.strip_prefix("- ").or_else(|| t.strip_prefix("* ")) {
        return Some((indent, "ul", r));
    }
    let digits = t.chars().take_while(char::is_ascii_digit).count();
    if (1..=9).contains(&digits) {
        if let Some(r) = t[digits..].strip_prefix(". ") {
            return Some((indent, "ol", r));
        }
    }
    None
}

/// The cells of a table row `| a | b |`, split on `|` outside code spans.
fn cells(row: &str) -> Vec<String> {
    let inner = row.trim().trim_start_matches('|');
    let inner = inner.strip_suffix('|').unwrap_or(inner);
    let mut out = Vec::new();
    let mut cell = String::new();
    let mut in_code = false;
    let mut chars = inner.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&'|') => {
                cell.push('|');
                chars.next();
            }
            '`' => {
                in_code = !in_code;
                cell.push(c);
            }
            '|' if !in_code => out.push(std::mem::take(&mut cell).trim().to_string()),
            _ => cell.push(c),
        }
    }
    out.push(cell.trim().to_string());
    out
}

/// A delimiter row's alignments (`left`, `center`, `right` or none), or
/// `None` if `line` is not one.
fn delimiter_row(line: &str) -> Option<Vec<Option<&'static str>>> {
    let t = line.trim();
    if !t.starts_with('|') || !t.contains('-') {
        return None;
    }
    cells(t)
        .iter()
        .map(|c| {
            let dashes = c.trim_matches(':');
            if dashes.is_empty() || !dashes.chars().all(|ch| ch == '-') {
                return None;
            }
            Some(match (c.starts_with(':'), c.ends_with(':')) {
                (true, true) => Some("center"),
                (false, true) => Some("right"),
                (true, false) => Some("left"),
                (false, false) => None,
            })
        })
        .collect()
}

/// A table: the first row is the header; rows are padded or cut to the
/// header's width, as GitHub does.
fn table(rows: &[Vec<String>], align: &[Option<&str>]) -> String {
    let width = rows[0].len();
    let mut h = String::from("<table class=\"md\">\n");
    for (r, row) in rows.iter().enumerate() {
        let tag = if r == 0 { "th" } else { "td" };
        if r == 0 {
            h.push_str("<thead>\n");
        } else if r == 1 {
            h.push_str("<tbody>\n");
        }
        h.push_str("<tr>");
        for c in 0..width {
            let text = row.get(c).map_or("", String::as_str);
            match align.get(c).copied().flatten() {
                Some(a) => {
                    let _ = write!(
                        h,
                        "<{tag} style=\"text-align:{a}\">{}</{tag}>",
                        inline(text)
                    );
                }
                None => {
                    let _ = write!(h, "<{tag}>{}</{tag}>", inline(text));
                }
            }
        }
        h.push_str("</tr>\n");
        if r == 0 {
            h.push_str("</thead>\n");
        }
    }
    if rows.len() > 1 {
        h.push_str("</tbody>\n");
    }
    h.push_str("</table>\n");
    h
}

/// Inline Markdown of one paragraph, cell or item.
pub fn inline(text: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(c) = rest.chars().next() {
        if let Some((html, used)) = code_span(rest)
            .or_else(|| link(rest))
            .or_else(|| emphasis(rest, "**", "strong"))
            .or_else(|| emphasis(rest, "*", "em"))
            .or_else(|| underscore_emphasis(rest, &out))
        {
            out.push_str(&html);
            rest = &rest[used..];
            continue;
        }
        out.push_str(&escape(&c.to_string()));
        rest = &rest[c.len_utf8()..];
    }
    out
}

/// A code span of one or two backticks at the start of `s`.
fn code_span(s: &str) -> Option<(String, usize)> {
    let ticks = s.chars().take_while(|&c| c == '`').count();
    if ticks == 0 || ticks > 2 {
        return None;
    }
    let fence = &s[..ticks];
    let end = s[ticks..].find(fence)?;
    let body = s[ticks..ticks + end].trim();
    Some((
        format!("<code>{}</code>", escape(body)),
        ticks + end + ticks,
    ))
}

/// `[text](target)` or an intra-doc `` [`x`] `` at the start of `s`.
fn link(s: &str) -> Option<(String, usize)> {
    let body = s.strip_prefix('[')?;
    let close = closing_bracket(body)?;
    let label = &body[..close];
    let after = &body[close + 1..];
    if let Some(target) = after.strip_prefix('(') {
        let end = target.find(')')?;
        let url = &target[..end];
        let used = 1 + close + 1 + 1 + end + 1;
        let html = if url.starts_with("https://") || url.starts_with("http://") {
            format!("<a href=\"{}\">{}</a>", escape(url), inline(label))
        } else {
            // An intra-doc path: the page shows the name only.
            inline(label)
        };
        return Some((html, used));
    }
    // `[`x`]` alone is an intra-doc link; other brackets are text (`[0, 1)`).
    (label.starts_with('`') && label.ends_with('`') && label.len() > 1)
        .then(|| (inline(label), 1 + close + 1))
}

/// The index in `s` of the `]` closing an already open `[`, skipping code.
fn closing_bracket(s: &str) -> Option<usize> {
    let mut depth = 0;
    let mut in_code = false;
    for (i, c) in s.char_indices() {
        match c {
            '`' => in_code = !in_code,
            '[' if !in_code => depth += 1,
            ']' if !in_code && depth == 0 => return Some(i),
            ']' if !in_code => depth -= 1,
            _ => {}
        }
    }
    None
}

/// `<tag>` emphasis delimited by `delim` at the start of `s`: the opening
/// delimiter must be followed, and the closing one preceded, by a
/// non-space (CommonMark's flanking rule).
fn emphasis(s: &str, delim: &str, tag: &str) -> Option<(String, usize)> {
    let body = s.strip_prefix(delim)?;
    if body.starts_with(char::is_whitespace) || body.starts_with(delim) {
        return None;
    }
    let mut from = 0;
    while let Some(k) = body[from..].find(delim) {
        let end = from + k;
        // Not inside a code span, not a longer run, closing flanking.
        let before = body[..end].chars().next_back();
        let code_open = body[..end].matches('`').count() % 2 == 1;
        let longer = delim == "*" && body[end + 1..].starts_with('*');
        if end > 0 && !code_open && !longer && !before.is_some_and(char::is_whitespace) {
            return Some((
                format!("<{tag}>{}</{tag}>", inline(&body[..end])),
                delim.len() + end + delim.len(),
            ));
        }
        from = end + delim.len();
    }
    None
}

/// `_emphasis_`, only at word boundaries (so `snake_case` is text); `out`
/// is what precedes.
fn underscore_emphasis(s: &str, out: &str) -> Option<(String, usize)> {
    if out.chars().next_back().is_some_and(char::is_alphanumeric) {
        return None;
    }
    let (html, used) = emphasis(s, "_", "em")?;
    let after = s[used..].chars().next();
    (!after.is_some_and(char::is_alphanumeric)).then_some((html, used))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_become_html_tables_with_alignment() {
        let md = "Layers:\n\n| layer | 0 | 1 |\n|---|:---:|--:|\n| scale `t` | 1 | 1.5 |\n| made from | image | `a|b` |\n\nAfter.";
        let html = to_html(md);
        assert_eq!(
            html,
            "<p>Layers:</p>\n<table class=\"md\">\n<thead>\n<tr><th>layer</th><th style=\"text-align:center\">0</th><th style=\"text-align:right\">1</th></tr>\n</thead>\n<tbody>\n<tr><td>scale <code>t</code></td><td style=\"text-align:center\">1</td><td style=\"text-align:right\">1.5</td></tr>\n<tr><td>made from</td><td style=\"text-align:center\">image</td><td style=\"text-align:right\"><code>a|b</code></td></tr>\n</tbody>\n</table>\n<p>After.</p>\n"
        );
        // A `|` line without a delimiter row below is text.
        assert_eq!(to_html("| a | b |\nmore"), "<p>| a | b | more</p>\n");
    }

    #[test]
    fn headings_lists_and_code() {
        let md = "# Algorithm\n1. **Scale space**: first\n   continued.\n   - nested `x`\n   - second\n2. Then\nlazy.\n\n## Example\n```\nlet a = 1;\n# hidden();\n```\n```text\n# shown\n```";
        assert_eq!(
            to_html(md),
            "<h3>Algorithm</h3>\n<ol>\n<li><strong>Scale space</strong>: first continued.\n<ul>\n<li>nested <code>x</code></li>\n<li>second</li>\n</ul>\n</li>\n<li>Then lazy.</li>\n</ol>\n<h4>Example</h4>\n<pre><code>let a = 1;</code></pre>\n<pre><code># shown</code></pre>\n"
        );
    }

    #[test]
    fn inline_markup_and_what_stays_text() {
        assert_eq!(
            inline("*long* when `d > 1`; a * b; snake_case_name; _em_; 2·x"),
            "<em>long</em> when <code>d &gt; 1</code>; a * b; snake_case_name; <em>em</em>; 2·x"
        );
        assert_eq!(
            inline("[`agast`](crate::features::agast) and [`Sift`], [0, 360) and [docs](https://opencv.org/)"),
            "<code>agast</code> and <code>Sift</code>, [0, 360) and <a href=\"https://opencv.org/\">docs</a>"
        );
        assert_eq!(inline("``a ` b``<br>"), "<code>a ` b</code>&lt;br&gt;");
        assert_eq!(
            inline("**bold `x`** *"),
            "<strong>bold <code>x</code></strong> *"
        );
    }

    #[test]
    fn every_detectors_docs_render_to_balanced_xml() {
        use vpr::features::{akaze, brisk, orb, sift, surf};
        let img = vpr::image::GrayImage::filled(64, 64, 0);
        let all = [
            orb::Orb::new(orb::OrbParams::default())
                .unwrap()
                .stages(&img),
            brisk::Brisk::new(brisk::BriskParams::default())
                .unwrap()
                .stages(&img),
            sift::Sift::default().stages(&img),
            akaze::Akaze::new(akaze::AkazeParams::default())
                .unwrap()
                .stages(&img),
            surf::Surf::default().stages(&img),
        ];
        let mut tables = 0;
        for stages in all {
            let stages = stages.unwrap();
            for doc in std::iter::once(&stages.doc).chain(stages.stages.iter().map(|s| &s.doc)) {
                let html = format!("<div>{}</div>", to_html(doc));
                let parsed = roxmltree::Document::parse(&html);
                assert!(
                    parsed.is_ok(),
                    "{}: {:?}\n{html}",
                    stages.detector,
                    parsed.err()
                );
                assert!(!html.contains("|---"), "{html}");
                tables += html.matches("<table").count();
            }
        }
        // BRISK's layer table and AKAZE's diffusivity table at least.
        assert!(tables >= 2, "{tables}");
    }
}
