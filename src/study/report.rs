//! `report.md` and `report.html` from one list of blocks.
//!
//! The report is built once as [`Block`]s (headings, paragraphs, tables,
//! figures, pictures) and rendered twice: as Markdown, where figures and
//! pictures are links to the files next to it, and as a self-contained HTML
//! page, where SVG figures are inlined and PNG pictures embedded as
//! `data:image/png;base64` URIs, so it opens from disk with nothing else.

use crate::util::escape_markup;

/// One element of the report.
#[derive(Clone, Debug)]
pub enum Block {
    /// A heading of level 1–3.
    Heading(u8, String),
    /// A paragraph (plain text; `**bold**` is not interpreted).
    Para(String),
    /// A table: header, rows.
    Table(Vec<String>, Vec<Vec<String>>),
    /// An SVG figure: file name, SVG text, caption.
    Svg(String, String, String),
    /// A PNG picture: file name, PNG bytes, caption.
    Png(String, Vec<u8>, String),
}

/// Quotes a CSV field when it holds a comma, a quote or a line break.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn md_cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

/// The Markdown text.
pub fn markdown(blocks: &[Block]) -> String {
    let mut out = String::new();
    for b in blocks {
        match b {
            Block::Heading(level, text) => {
                out.push_str(&"#".repeat(usize::from(*level).clamp(1, 6)));
                out.push(' ');
                out.push_str(text);
                out.push_str("\n\n");
            }
            Block::Para(text) => {
                out.push_str(text);
                out.push_str("\n\n");
            }
            Block::Table(header, rows) => {
                let line = |cells: &[String]| {
                    let cells: Vec<String> = cells.iter().map(|c| md_cell(c)).collect();
                    format!("| {} |\n", cells.join(" | "))
                };
                out.push_str(&line(header));
                out.push_str(&format!("|{}\n", "---|".repeat(header.len())));
                for r in rows {
                    out.push_str(&line(r));
                }
                out.push('\n');
            }
            Block::Svg(file, _, caption) | Block::Png(file, _, caption) => {
                out.push_str(&format!(
                    "![{}]({file})\n\n*{}*\n\n",
                    md_cell(caption),
                    caption
                ));
            }
        }
    }
    out
}

/// `s` escaped for HTML text, each pair of backticks (Markdown's code span)
/// rendered as `<code>…</code>`; a backtick left unpaired stays as it is.
fn html_text(s: &str) -> String {
    let parts: Vec<&str> = s.split('`').collect();
    let paired = parts.len() - 1 - (parts.len() - 1) % 2;
    let mut out = String::new();
    for (i, part) in parts.iter().enumerate() {
        let escaped = escape_markup(part);
        match i {
            0 => out.push_str(&escaped),
            i if i > paired => {
                out.push('`');
                out.push_str(&escaped);
            }
            i if i % 2 == 1 => out.push_str(&format!("<code>{escaped}")),
            _ => out.push_str(&format!("</code>{escaped}")),
        }
    }
    out
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// The self-contained HTML page.
pub fn html(title: &str, blocks: &[Block]) -> String {
    let mut out = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>\nbody {{ font-family: sans-serif; max-width: 1200px; margin: 2em auto; padding: 0 1em; color: #222; }}\ntable {{ border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }}\nth, td {{ border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }}\nth {{ background: #f2f2f2; }}\nfigure {{ margin: 1.5em 0; overflow-x: auto; }}\nfigcaption {{ font-style: italic; color: #555; }}\nimg {{ max-width: 100%; }}\n</style>\n</head>\n<body>\n",
        escape_markup(title)
    );
    for b in blocks {
        match b {
            Block::Heading(level, text) => {
                let l = (*level).clamp(1, 6);
                out.push_str(&format!("<h{l}>{}</h{l}>\n", html_text(text)));
            }
            Block::Para(text) => out.push_str(&format!("<p>{}</p>\n", html_text(text))),
            Block::Table(header, rows) => {
                out.push_str("<table>\n<tr>");
                for h in header {
                    out.push_str(&format!("<th>{}</th>", html_text(h)));
                }
                out.push_str("</tr>\n");
                for r in rows {
                    out.push_str("<tr>");
                    for c in r {
                        out.push_str(&format!("<td>{}</td>", html_text(c)));
                    }
                    out.push_str("</tr>\n");
                }
                out.push_str("</table>\n");
            }
            Block::Svg(_, svg, caption) => {
                out.push_str(&format!(
                    "<figure>\n{}<figcaption>{}</figcaption>\n</figure>\n",
                    svg,
                    html_text(caption)
                ));
            }
            Block::Png(file, bytes, caption) => {
                out.push_str(&format!(
                    "<figure>\n<img alt=\"{}\" src=\"data:image/png;base64,{}\">\n<figcaption>{}</figcaption>\n</figure>\n",
                    escape_markup(file),
                    base64(bytes),
                    html_text(caption)
                ));
            }
        }
    }
    out.push_str("</body>\n</html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
    }

    #[test]
    fn both_renderings_hold_every_block() {
        let blocks = vec![
            Block::Heading(1, "T<1>".into()),
            Block::Para("a & b".into()),
            Block::Table(
                vec!["x".into(), "y".into()],
                vec![vec!["1|2".into(), "3".into()]],
            ),
            Block::Svg("f.svg".into(), "<svg></svg>".into(), "fig".into()),
            Block::Png("p.png".into(), vec![1, 2, 3], "pic".into()),
        ];
        let md = markdown(&blocks);
        assert!(
            md.contains("# T<1>") && md.contains("| 1\\|2 | 3 |") && md.contains("![fig](f.svg)")
        );
        let html = html("t", &blocks);
        assert!(html.contains("<h1>T&lt;1&gt;</h1>") && html.contains("<svg></svg>"));
        assert!(html.contains("data:image/png;base64,AQID"));
        assert_eq!(
            html_text("`vpr eval` on `a<b` and 1` tick"),
            "<code>vpr eval</code> on <code>a&lt;b</code> and 1` tick"
        );
    }
}
