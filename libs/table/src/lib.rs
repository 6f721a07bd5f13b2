//! The project's one table printer: a header and rows of cells, printed as a Markdown table (the
//! QoS and parameter tables of the README and `docs/parameters.md`, the benchmark's result table,
//! `report.md`) or as an HTML table (`index.html`). Cells are printed as given: a caller whose
//! text may hold a `|` escapes it (`\|`) itself.

use std::fmt::Write;

/// A table: header and rows of cells.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn new<S: Into<String>>(header: impl IntoIterator<Item = S>) -> Self {
        Self {
            header: header.into_iter().map(Into::into).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row.
    pub fn row<S: Into<String>>(&mut self, cells: impl IntoIterator<Item = S>) -> &mut Self {
        self.rows.push(cells.into_iter().map(Into::into).collect());
        self
    }

    /// `| a | b |` lines: the header, the `| --- |` rule, one line per row.
    pub fn markdown(&self) -> String {
        fn line(out: &mut String, cells: &[String]) {
            out.push('|');
            for c in cells {
                let _ = write!(out, " {c} |");
            }
            out.push('\n');
        }
        let mut s = String::new();
        line(&mut s, &self.header);
        s.push('|');
        s.push_str(&" --- |".repeat(self.header.len()));
        s.push('\n');
        for r in &self.rows {
            line(&mut s, r);
        }
        s
    }

    /// A `<table>` with `<th>` header cells, text escaped.
    pub fn html(&self) -> String {
        let esc = |s: &str| {
            s.replace('&', "&amp;")
                .replace('<', "&lt;")
                .replace('>', "&gt;")
        };
        let mut s = String::from("<table>\n<tr>");
        for h in &self.header {
            let _ = write!(s, "<th>{}</th>", esc(h));
        }
        s.push_str("</tr>\n");
        for r in &self.rows {
            s.push_str("<tr>");
            for c in r {
                let _ = write!(s, "<td>{}</td>", esc(c));
            }
            s.push_str("</tr>\n");
        }
        s.push_str("</table>\n");
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_has_the_header_the_rule_and_one_line_per_row() {
        let mut t = Table::new(["part", "figure", ""]);
        t.row(["1", "rate", "met"]).row(["2", "a | b", ""]);
        assert_eq!(
            t.markdown(),
            "| part | figure |  |\n| --- | --- | --- |\n| 1 | rate | met |\n| 2 | a | b |  |\n"
        );
    }

    #[test]
    fn html_escapes_the_text() {
        let mut t = Table::new(["a<b"]);
        t.row(["x & y"]);
        assert_eq!(
            t.html(),
            "<table>\n<tr><th>a&lt;b</th></tr>\n<tr><td>x &amp; y</td></tr>\n</table>\n"
        );
    }
}
