//! The one document model of every report (`run`, `reproduce`, `tune`): a report builds a
//! list of [`Block`]s once, and [`render_md`] and [`render_html`] turn that list into
//! `report.md` and a self-contained `report.html` (inline CSS, every figure an inline SVG,
//! no external resource), so the two files say the same thing.
//!
//! Figures are referenced by stem: the markdown links `figures/{stem}.png`, the html inlines
//! the SVG text of the [`FigOut`] of that stem. Inline markup is the markdown subset the
//! reports use: `code`, *emphasis* and **strong** (see [`inline`]).
//!
//! The self-contained sections (Sobol, subset) are written as [`Piece`]s, a subset of the
//! blocks, and put into a document with [`push_pieces`].

use std::collections::HashMap;
use std::fmt::Write as _;

/// One block of a report.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// Heading level (1..=3), text, anchor id.
    H(u8, String, String),
    P(String),
    /// A highlighted remark (diverged plants, missing statistics).
    Note(String),
    List(Vec<String>),
    Table {
        head: Vec<String>,
        rows: Vec<Vec<String>>,
    },
    Code(String),
    /// A figure by stem (`figures/{stem}.png|svg`).
    Fig(String),
    /// Collapsible (HTML) verbatim text.
    Details(String, String),
}

/// A rendered figure of a report: its caption and its SVG text (`None`, with the reason in
/// `error`, when it could not be rendered; such a figure is left out of both reports).
#[derive(Debug, Clone)]
pub struct FigOut {
    pub caption: String,
    pub svg: Option<String>,
    pub error: Option<String>,
}

/// The elements a self-contained section is built from (the Sobol and subset sections): the
/// blocks such a section may use, with figures by stem. [`push_pieces`] maps them onto
/// [`Block`]s.
#[derive(Debug, Clone, PartialEq)]
pub enum Piece {
    /// Heading level, text, anchor id.
    Heading(u8, String, String),
    Para(String),
    /// A highlighted remark.
    Note(String),
    Table {
        head: Vec<String>,
        rows: Vec<Vec<String>>,
    },
    /// A figure by stem (`figures/{stem}.png|svg`).
    Figure(String),
}

/// A self-contained section's pieces as document blocks; figures through `fig` (which
/// keeps only the rendered ones).
pub fn push_pieces(d: &mut Vec<Block>, pieces: Vec<Piece>, fig: &dyn Fn(&mut Vec<Block>, String)) {
    for p in pieces {
        match p {
            Piece::Heading(l, t, id) => d.push(Block::H(l, t, id)),
            Piece::Para(t) => d.push(Block::P(t)),
            Piece::Note(t) => d.push(Block::Note(t)),
            Piece::Table { head, rows } => d.push(Block::Table { head, rows }),
            Piece::Figure(stem) => fig(d, stem),
        }
    }
}

/// A two-column key–value table (no header row; the html gives it the `kv` style).
pub fn kv_table(rows: Vec<(String, String)>) -> Block {
    Block::Table {
        head: vec![String::new(), String::new()],
        rows: rows.into_iter().map(|(k, v)| vec![k, v]).collect(),
    }
}

pub fn md_cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

pub fn render_md(doc: &[Block], figs: &HashMap<String, FigOut>) -> String {
    let mut s = String::new();
    for b in doc {
        match b {
            Block::H(l, t, _) => {
                let _ = writeln!(s, "{} {t}\n", "#".repeat(*l as usize));
            }
            Block::P(t) => {
                let _ = writeln!(s, "{t}\n");
            }
            Block::Note(t) => {
                let _ = writeln!(s, "> **Note.** {t}\n");
            }
            Block::List(items) => {
                for i in items {
                    let _ = writeln!(s, "- {i}");
                }
                s.push('\n');
            }
            Block::Table { head, rows } => {
                let _ = writeln!(
                    s,
                    "| {} |",
                    head.iter()
                        .map(|h| md_cell(h))
                        .collect::<Vec<_>>()
                        .join(" | ")
                );
                let _ = writeln!(s, "|{}", "---|".repeat(head.len()));
                for r in rows {
                    let _ = writeln!(
                        s,
                        "| {} |",
                        r.iter().map(|c| md_cell(c)).collect::<Vec<_>>().join(" | ")
                    );
                }
                s.push('\n');
            }
            Block::Code(t) => {
                let _ = writeln!(s, "```toml\n{t}\n```\n");
            }
            Block::Details(title, t) => {
                let _ = writeln!(s, "{title}:\n\n```toml\n{}\n```\n", t.trim_end());
            }
            Block::Fig(stem) => {
                if let Some(f) = figs.get(stem) {
                    if f.error.is_none() {
                        let _ = writeln!(
                            s,
                            "![{}](figures/{stem}.png)\n\n*{}*\n",
                            md_cell(&f.caption),
                            f.caption
                        );
                    }
                }
            }
        }
    }
    s
}

pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            _ => o.push(c),
        }
    }
    o
}

/// Escaped text with `code` spans, *emphasis* and **strong** text. As in markdown, a `*` opens emphasis only
/// when a non-space follows it and a later `*` preceded by a non-space closes it; any other
/// `*` (a significance star such as `+0.27 *`) is kept as text.
pub fn inline(s: &str) -> String {
    let mut o = String::new();
    for (i, part) in s.split('`').enumerate() {
        if i % 2 == 1 {
            let _ = write!(o, "<code>{}</code>", esc(part));
        } else {
            o.push_str(&emphasis(part));
        }
    }
    o
}

/// `**x**` → `<strong>x</strong>` and `*x*` → `<em>x</em>` by the rule of [`inline`];
/// everything else escaped as text.
fn emphasis(s: &str) -> String {
    let c: Vec<char> = s.chars().collect();
    let mut o = String::new();
    let mut i = 0;
    while i < c.len() {
        if c[i] == '*'
            && c.get(i + 1) == Some(&'*')
            && c.get(i + 2)
                .is_some_and(|n| !n.is_whitespace() && *n != '*')
        {
            let close = (i + 3..c.len().saturating_sub(1))
                .find(|&j| c[j] == '*' && c[j + 1] == '*' && !c[j - 1].is_whitespace());
            if let Some(j) = close {
                let inner: String = c[i + 2..j].iter().collect();
                let _ = write!(o, "<strong>{}</strong>", emphasis(&inner));
                i = j + 2;
                continue;
            }
        }
        if c[i] == '*'
            && c.get(i + 1)
                .is_some_and(|n| !n.is_whitespace() && *n != '*')
        {
            let close = (i + 2..c.len()).find(|&j| c[j] == '*' && !c[j - 1].is_whitespace());
            if let Some(j) = close {
                let inner: String = c[i + 1..j].iter().collect();
                let _ = write!(o, "<em>{}</em>", esc(&inner));
                i = j + 1;
                continue;
            }
        }
        o.push_str(&esc(&c[i].to_string()));
        i += 1;
    }
    o
}

/// Make a plotters SVG document embeddable inline: drop the XML prolog and the namespace
/// declarations (implicit for inline SVG in HTML), and let it scale with the page.
/// The `width` of an SVG document's root element, in pixels.
fn svg_width(svg: &str) -> Option<f64> {
    let root = &svg[svg.find("<svg")?..];
    let root = &root[..root.find('>')?];
    let at = root.find(" width=\"")? + 8;
    root[at..]
        .split('"')
        .next()?
        .trim_end_matches("px")
        .parse()
        .ok()
}

pub fn inline_svg(svg: &str) -> String {
    let mut s = svg.trim();
    if s.starts_with("<?xml") {
        if let Some(i) = s.find("?>") {
            s = s[i + 2..].trim_start();
        }
    }
    let mut out = s.to_string();
    for attr in [
        "xmlns=\"http://www.w3.org/2000/svg\"",
        "xmlns:xlink=\"http://www.w3.org/1999/xlink\"",
    ] {
        out = out.replacen(attr, "", 1);
    }
    out
}

/// A table cell of words (a description such as "peak task-space position error"), not a
/// number with a unit or a verdict: two words or more of letters, outside code spans, and not
/// starting like a number, interval or bound. A column with such a cell is left-aligned and
/// may wrap in the html, so a table with a long description column fits the page instead of
/// hiding its last columns behind a scroll bar.
fn is_prose(cell: &str) -> bool {
    if cell.starts_with(|c: char| c.is_ascii_digit() || "+-−<>≤≥[{(".contains(c)) {
        return false;
    }
    let outside_code: String = cell.split('`').step_by(2).collect::<Vec<_>>().join(" ");
    outside_code
        .split(|c: char| c.is_whitespace() || ",;:()".contains(c))
        .filter(|w| w.chars().filter(|c| c.is_alphabetic()).count() >= 2)
        .filter(|w| w.chars().all(|c| c.is_alphabetic() || c == '-'))
        .count()
        >= 2
}

const CSS: &str = r#"
:root { --fg:#1d2430; --muted:#5b6575; --line:#d8dde6; --bg:#ffffff; --alt:#f5f7fa; --accent:#1f77b4; --warn:#fff4e5; --warnline:#f0a030; }
* { box-sizing: border-box; }
body { margin:0; font-family: -apple-system, "Segoe UI", Roboto, "DejaVu Sans", Arial, sans-serif; color:var(--fg); background:var(--bg); line-height:1.5; }
main { max-width: 1180px; margin: 0 auto; padding: 24px 28px 64px; }
h1 { font-size: 1.9em; margin: 0.2em 0 0.4em; }
h2 { font-size: 1.45em; margin-top: 2.2em; padding-bottom: 0.2em; border-bottom: 2px solid var(--line); }
h3 { font-size: 1.15em; margin-top: 1.6em; color: var(--accent); }
nav { background: var(--alt); border: 1px solid var(--line); border-radius: 6px; padding: 10px 18px; margin: 1em 0; }
nav ul { margin: 0.3em 0; padding-left: 1.2em; columns: 2; }
nav a, a { color: var(--accent); text-decoration: none; }
.table-wrap { max-width: 100%; overflow-x: auto; margin: 0.8em 0 1.2em; }
table { border-collapse: collapse; font-size: 0.92em; }
th, td { border: 1px solid var(--line); padding: 4px 9px; text-align: right; white-space: nowrap; }
th { background: #e9eef5; text-align: center; white-space: normal; }
td:first-child, th:first-child { text-align: left; }
tr:nth-child(even) td { background: var(--alt); }
td.t { text-align: left; white-space: normal; min-width: 12em; }
td.v-pass, td.v-fail, td.v-undecided { font-weight: 700; text-align: center; }
td.v-pass { background: #d7f0dc; color: #135c22; }
td.v-fail { background: #f8d5d3; color: #8a1712; }
td.v-undecided { background: #fbeccb; color: #6b4a00; }
table.kv td { text-align: left; white-space: normal; }
table.kv td:first-child { font-weight: 600; white-space: nowrap; }
code { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 0.92em; background: #eef1f5; padding: 0 3px; border-radius: 3px; }
pre { background: var(--alt); border: 1px solid var(--line); border-radius: 6px; padding: 10px 14px; overflow-x: auto; font-size: 0.85em; }
pre code { background: none; padding: 0; }
.note { background: var(--warn); border-left: 4px solid var(--warnline); padding: 8px 14px; margin: 1em 0; border-radius: 4px; }
figure { margin: 1.2em 0 1.8em; }
.fig-scroll { max-width: 100%; overflow-x: auto; }
figure svg { display: block; width: 100%; height: auto; border: 1px solid var(--line); border-radius: 4px; }
td:first-child, th:first-child { position: sticky; left: 0; z-index: 1; background: var(--bg); box-shadow: 1px 0 0 var(--line); }
th:first-child { background: #e9eef5; }
tr:nth-child(even) td:first-child { background: var(--alt); }
p, li, figcaption, h1, h2, h3, h4 { overflow-wrap: anywhere; }
@media (max-width: 640px) {
  main { padding: 12px 10px 40px; }
  nav ul { columns: 1; }
  h1 { font-size: 1.5em; }
}
figcaption { color: var(--muted); font-size: 0.9em; margin-top: 0.3em; }
details summary { cursor: pointer; color: var(--accent); }
"#;

pub fn render_html(doc: &[Block], figs: &HashMap<String, FigOut>, title: &str) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n",
        esc(title)
    );
    // Table of contents after the first heading (and description).
    let toc: Vec<(String, String)> = doc
        .iter()
        .filter_map(|b| match b {
            Block::H(2, t, id) => Some((t.clone(), id.clone())),
            _ => None,
        })
        .collect();
    let mut toc_done = false;
    for b in doc {
        if let Block::H(2, _, _) = b {
            if !toc_done {
                s.push_str("<nav><strong>Contents</strong><ul>\n");
                for (t, id) in &toc {
                    let _ = writeln!(s, "<li><a href=\"#{}\">{}</a></li>", esc(id), inline(t));
                }
                s.push_str("</ul></nav>\n");
                toc_done = true;
            }
        }
        match b {
            Block::H(l, t, id) => {
                let _ = writeln!(s, "<h{l} id=\"{}\">{}</h{l}>", esc(id), inline(t));
            }
            Block::P(t) => {
                let _ = writeln!(s, "<p>{}</p>", inline(t));
            }
            Block::Note(t) => {
                let _ = writeln!(
                    s,
                    "<div class=\"note\"><strong>Note.</strong> {}</div>",
                    inline(t)
                );
            }
            Block::List(items) => {
                s.push_str("<ul>\n");
                for i in items {
                    let _ = writeln!(s, "<li>{}</li>", inline(i));
                }
                s.push_str("</ul>\n");
            }
            Block::Table { head, rows } => {
                let kv = head.iter().all(|h| h.is_empty());
                // Wrapped so that a table wider than the page scrolls within itself.
                s.push_str(if kv {
                    "<div class=\"table-wrap\"><table class=\"kv\">\n"
                } else {
                    "<div class=\"table-wrap\"><table>\n<thead><tr>"
                });
                if !kv {
                    for h in head {
                        let _ = write!(s, "<th>{}</th>", inline(h));
                    }
                    s.push_str("</tr></thead>\n");
                }
                s.push_str("<tbody>\n");
                // A column holding a description is left-aligned and wraps as a whole.
                let cols = rows.iter().map(Vec::len).max().unwrap_or(0);
                let prose: Vec<bool> = (0..cols)
                    .map(|j| rows.iter().any(|r| r.get(j).is_some_and(|c| is_prose(c))))
                    .collect();
                for r in rows {
                    s.push_str("<tr>");
                    for (c, &t) in r.iter().zip(&prose) {
                        // A verdict cell is coloured by its outcome.
                        let class = match c.as_str() {
                            "PASS" => " class=\"v-pass\"",
                            "FAIL" => " class=\"v-fail\"",
                            "UNDECIDED" => " class=\"v-undecided\"",
                            _ if t => " class=\"t\"",
                            _ => "",
                        };
                        let _ = write!(s, "<td{class}>{}</td>", inline(c));
                    }
                    s.push_str("</tr>\n");
                }
                s.push_str("</tbody></table></div>\n");
            }
            Block::Code(t) => {
                let _ = writeln!(s, "<pre><code>{}</code></pre>", esc(t));
            }
            Block::Details(title, t) => {
                let _ = writeln!(
                    s,
                    "<details><summary>{}</summary><pre><code>{}</code></pre></details>",
                    esc(title),
                    esc(t.trim_end())
                );
            }
            Block::Fig(stem) => {
                if let Some(FigOut {
                    caption,
                    svg: Some(svg),
                    ..
                }) = figs.get(stem)
                {
                    // A narrow screen scrolls the figure within its box rather than
                    // shrinking its text below legibility: it keeps at least 60 % of its
                    // drawn width.
                    let min = svg_width(svg).map_or(String::new(), |w| {
                        format!(" style=\"min-width: {}px\"", (0.6 * w).round())
                    });
                    let _ = writeln!(
                        s,
                        "<figure id=\"fig-{}\">\n<div class=\"fig-scroll\"><div{min}>{}</div></div>\n<figcaption>{}</figcaption>\n</figure>",
                        esc(stem),
                        inline_svg(svg),
                        inline(caption)
                    );
                }
            }
        }
    }
    s.push_str("</main>\n</body>\n</html>\n");
    s
}

// ------------------------------------------------------------------------ checks

/// The checks the tests run on the report of every command (`run`, `reproduce`, `tune`).
#[cfg(test)]
pub(crate) mod check {
    /// The text a reader sees in an html document: no style, no svg, no tags, entities
    /// decoded.
    pub fn visible_text(html: &str) -> String {
        let mut h = html.to_string();
        for (open, close) in [("<style", "</style>"), ("<svg", "</svg>")] {
            while let Some(a) = h.find(open) {
                let b = h[a..].find(close).map_or(h.len(), |b| a + b + close.len());
                h.replace_range(a..b, " ");
            }
        }
        let mut out = String::new();
        let mut in_tag = false;
        for c in h.chars() {
            match c {
                '<' => in_tag = true,
                '>' if in_tag => in_tag = false,
                _ if !in_tag => out.push(c),
                _ => {}
            }
        }
        out.replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&quot;", "\"")
            .replace("&amp;", "&")
    }

    /// What [`report_problems`] found.
    pub struct Checked {
        /// One line per problem (empty when all is well).
        pub problems: Vec<String>,
        /// Markdown table cells checked against the html.
        pub cells: usize,
        /// Of those, cells with a lone `*` (a significance star).
        pub starred: usize,
        /// Figures: inline svg in the html, each linked as `figures/*.png` in the markdown.
        pub figures: usize,
    }

    /// What a pair of reports rendered from one document must satisfy: every cell of every
    /// markdown table appears, character for character, in the html's visible text; every
    /// html table sits in a scrolling wrapper; the html is one self-contained document (no
    /// external reference, image, link, script or url) that inlines as svg every figure the
    /// markdown links.
    pub fn report_problems(md: &str, html: &str) -> Checked {
        let text = visible_text(html);
        let mut problems = Vec::new();
        let (mut cells, mut starred) = (0, 0);
        for line in md
            .lines()
            .filter(|l| l.starts_with("| ") && !l.contains("---|"))
        {
            let inner = line.trim_start_matches("| ").trim_end_matches(" |");
            for cell in inner.split(" | ") {
                // Code spans render as their text; a `*x*` pair is emphasis (markup, not text).
                let cell = cell.replace('`', "").replace("\\|", "|");
                if cell.matches('*').count() >= 2 {
                    continue;
                }
                starred += cell.contains('*') as usize;
                cells += 1;
                if !text.contains(&cell) {
                    problems.push(format!("html lost characters of the cell {cell:?}"));
                }
            }
        }
        if html.matches("<table").count()
            != html.matches("<div class=\"table-wrap\"><table").count()
        {
            problems.push("a table outside the scrolling wrapper".into());
        }
        for bad in [
            "http://", "https://", "<img", "<link", "<script", "src=", "url(",
        ] {
            if html.contains(bad) {
                problems.push(format!("html contains {bad} (not self-contained)"));
            }
        }
        let figures = html.matches("<svg").count();
        let links = md.matches("](figures/").count();
        if links != figures {
            problems.push(format!(
                "{figures} inline svg figures in the html, {links} figure links in the markdown"
            ));
        }
        if !html.starts_with("<!DOCTYPE html>") || !html.trim_end().ends_with("</html>") {
            problems.push("html is not one complete document".into());
        }
        Checked {
            problems,
            cells,
            starred,
            figures,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_markup_strong_emphasis_code_and_lone_stars() {
        assert_eq!(
            inline("**holds** at *10* Hz"),
            "<strong>holds</strong> at <em>10</em> Hz"
        );
        assert_eq!(inline("ρ = +0.27 *"), "ρ = +0.27 *");
        assert_eq!(inline("+0.5 **"), "+0.5 **");
        assert_eq!(inline("`a*b` & <c>"), "<code>a*b</code> &amp; &lt;c&gt;");
        assert_eq!(inline("**a *b* c**"), "<strong>a <em>b</em> c</strong>");
    }

    #[test]
    fn description_cells_wrap_and_numbers_stay_right_aligned() {
        for prose in [
            "peak task-space position error",
            "link 1 mass",
            "max task-space position error ≤ 0.5 mm",
            "torque variation per second, both joints (chattering)",
        ] {
            assert!(is_prose(prose), "{prose}");
        }
        for num in [
            "0.3334 [0.3276, 0.3393]",
            "0.01928 (no interval: n = 1)",
            "52 / 1000",
            "< 0.0001",
            "R = 0.064",
            "0.5019 mm",
            "{ uniform = [0.64, 0.96] }",
            "yes",
            "kg·m²",
            "`task.pos.max` ≤ 0.5 mm",
            "`dist_amp1` (N·m)",
        ] {
            assert!(!is_prose(num), "{num}");
        }
        let doc = vec![Block::Table {
            head: vec!["metric".into(), "what".into(), "p95".into()],
            rows: vec![
                vec![
                    "`tv`".into(),
                    "peak torque (either joint)".into(),
                    "23.8".into(),
                ],
                vec!["`n`".into(), "10 s (1000 steps)".into(), "1".into()],
            ],
        }];
        let html = render_html(&doc, &HashMap::new(), "t");
        assert!(
            html.contains("<td><code>tv</code></td><td class=\"t\">peak torque (either joint)</td><td>23.8</td>"),
            "{html}"
        );
        // The whole column, not only its word cells.
        assert!(
            html.contains("<td class=\"t\">10 s (1000 steps)</td><td>1</td>"),
            "{html}"
        );
        assert!(html.contains("td.t { text-align: left; white-space: normal;"));
        // Long headers wrap too rather than widen a numeric column past the page.
        assert!(
            html.contains("th { background: #e9eef5; text-align: center; white-space: normal; }")
        );
    }

    #[test]
    fn one_document_gives_the_same_text_in_both_renderers() {
        let mut figs = HashMap::new();
        figs.insert(
            "f".to_string(),
            FigOut {
                caption: "a *figure*".into(),
                svg: Some("<?xml version=\"1.0\"?><svg xmlns=\"http://www.w3.org/2000/svg\"><text>x</text></svg>".into()),
                error: None,
            },
        );
        figs.insert(
            "broken".to_string(),
            FigOut {
                caption: "not rendered".into(),
                svg: None,
                error: Some("too small".into()),
            },
        );
        let mut d = vec![Block::H(1, "T".into(), "t".into())];
        push_pieces(
            &mut d,
            vec![
                Piece::Heading(2, "Part | one".into(), "p1".into()),
                Piece::Table {
                    head: vec!["a".into(), "max |τ|".into()],
                    rows: vec![vec!["+0.27 *".into(), "**1** mm".into()]],
                },
                Piece::Figure("f".into()),
                Piece::Figure("broken".into()),
            ],
            &|d, stem| d.push(Block::Fig(stem)),
        );
        let md = render_md(&d, &figs);
        let html = render_html(&d, &figs, "T");
        assert!(md.contains("| a | max \\|τ\\| |"), "{md}");
        assert!(md.contains("![a *figure*](figures/f.png)"), "{md}");
        assert!(!md.contains("broken"), "{md}");
        assert!(html.contains("<strong>1</strong> mm"), "{html}");
        let c = check::report_problems(&md, &html);
        assert!(c.problems.is_empty(), "{:#?}", c.problems);
        assert_eq!((c.cells, c.starred, c.figures), (3, 1, 1));
        // The check catches a lost character, an external reference and a missing figure.
        let lossy = html.replace("+0.27 *", "+0.27 ");
        assert_eq!(check::report_problems(&md, &lossy).problems.len(), 1);
        let linked = html.replace("<main>", "<main><img src=\"x.png\">");
        assert_eq!(check::report_problems(&md, &linked).problems.len(), 2);
        let no_fig = html.replace("<svg", "<div");
        assert_eq!(check::report_problems(&md, &no_fig).problems.len(), 1);
    }
}
