//! A table of results, built once and rendered as Markdown (for the terminal and notes) or
//! as HTML (for reports), so both show the same columns and the same cells.

use std::fmt::Write;

/// How a column's cells line up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    Left,
    Right,
}

/// A titled table of text cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// A heading above the table in HTML; Markdown leaves it to the text around it.
    pub title: String,
    /// (header, alignment) per column.
    pub columns: Vec<(String, Align)>,
    /// One cell per column in each row.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with these columns and no rows yet.
    pub fn new(title: impl Into<String>, columns: &[(&str, Align)]) -> Self {
        Self {
            title: title.into(),
            columns: columns.iter().map(|(h, a)| (h.to_string(), *a)).collect(),
            rows: Vec::new(),
        }
    }

    /// Adds a row of cells.
    pub fn row(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }

    /// The table in GitHub Markdown, each line ending in a newline.
    pub fn markdown(&self) -> String {
        let line = |cells: &mut dyn Iterator<Item = &str>| {
            let mut s = String::from("|");
            for c in cells {
                let _ = write!(s, " {c} |");
            }
            s.push('\n');
            s
        };
        let mut out = line(&mut self.columns.iter().map(|c| c.0.as_str()));
        out.push('|');
        for (_, a) in &self.columns {
            out.push_str(match a {
                Align::Left => "---|",
                Align::Right => "---:|",
            });
        }
        out.push('\n');
        for r in &self.rows {
            out.push_str(&line(&mut r.iter().map(String::as_str)));
        }
        out
    }

    /// The table in HTML under an `<h2>` title, every text escaped.
    pub fn html(&self) -> String {
        let mut out = format!("<h2>{}</h2>\n<table><tr>", escape(&self.title));
        for (h, _) in &self.columns {
            let _ = write!(out, "<th>{}</th>", escape(h));
        }
        out.push_str("</tr>\n");
        for r in &self.rows {
            out.push_str("<tr>");
            for c in r {
                let _ = write!(out, "<td>{}</td>", escape(c));
            }
            out.push_str("</tr>\n");
        }
        out.push_str("</table>\n");
        out
    }
}

/// Text made safe inside HTML elements.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Table {
        let mut t = Table::new("a <b>", &[("name", Align::Left), ("n", Align::Right)]);
        t.row(vec!["x&y".into(), "1".into()]);
        t
    }

    #[test]
    fn markdown_has_header_alignment_and_rows() {
        assert_eq!(
            sample().markdown(),
            "| name | n |\n|---|---:|\n| x&y | 1 |\n"
        );
    }

    #[test]
    fn html_escapes_title_headers_and_cells() {
        assert_eq!(
            sample().html(),
            "<h2>a &lt;b&gt;</h2>\n<table><tr><th>name</th><th>n</th></tr>\n\
             <tr><td>x&amp;y</td><td>1</td></tr>\n</table>\n"
        );
    }
}
