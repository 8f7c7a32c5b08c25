//! The one table writer: the aligned text tables the binaries print (`granrot-bands`'
//! tracks, `granrot-sweep status`, `granrot-sim bench`), the Markdown tables the reports
//! write (docs/ACCURACY.md, docs/REPRODUCTION.md) and the CSV and JSON of a table, from the
//! same rows. Widths are counted in characters, so that names with `Ω` or `γ` line up; the
//! last column is not padded, so no line ends in blanks.

/// How a column's cells sit in its width.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Align {
    /// Text: names, states.
    Left,
    /// Numbers, so that their digits line up.
    Right,
}

/// A table of text cells under a row of headers.
#[derive(Clone, Debug, Default)]
pub struct Table {
    headers: Vec<String>,
    align: Vec<Align>,
    rows: Vec<Vec<String>>,
    indent: String,
    gap: usize,
}

impl Table {
    /// A table with these columns (header, alignment).
    pub fn new<S: Into<String>>(columns: impl IntoIterator<Item = (S, Align)>) -> Self {
        let (headers, align) = columns.into_iter().map(|(h, a)| (h.into(), a)).unzip();
        Table {
            headers,
            align,
            rows: Vec::new(),
            indent: String::new(),
            gap: 2,
        }
    }

    /// Text put before every line of [`Table::text`] (e.g. two spaces under a heading).
    pub fn indent(mut self, indent: &str) -> Self {
        self.indent = indent.to_string();
        self
    }

    /// Blanks between two columns of [`Table::text`] (2 unless set).
    pub fn gap(mut self, gap: usize) -> Self {
        self.gap = gap;
        self
    }

    /// A table whose columns are all [`Align::Left`]: Markdown rules of plain `---`, as the
    /// reports' tables have (their numbers carry units and notes, so they are text).
    pub fn plain<S: Into<String>>(headers: impl IntoIterator<Item = S>) -> Self {
        Self::new(headers.into_iter().map(|h| (h, Align::Left)))
    }

    /// Adds a row; missing cells are empty, cells past the last column are kept in it.
    pub fn row<S: Into<String>>(&mut self, cells: impl IntoIterator<Item = S>) -> &mut Self {
        let n = self.headers.len().max(1);
        let mut row: Vec<String> = cells.into_iter().map(Into::into).collect();
        if row.len() > n {
            let rest = row.split_off(n - 1).join(" ");
            row.push(rest);
        }
        row.resize(n, String::new());
        self.rows.push(row);
        self
    }

    /// The number of rows added.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether no row was added.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The table as aligned text, the header line first; every line ends in `\n`.
    pub fn text(&self) -> String {
        let widths: Vec<usize> = (0..self.headers.len())
            .map(|c| {
                std::iter::once(&self.headers[c])
                    .chain(self.rows.iter().map(|r| &r[c]))
                    .map(|s| s.chars().count())
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        let mut out = String::new();
        for line in std::iter::once(&self.headers).chain(&self.rows) {
            let mut text = self.indent.clone();
            for (c, cell) in line.iter().enumerate() {
                if c > 0 {
                    text.extend(std::iter::repeat_n(' ', self.gap));
                }
                let pad = widths[c] - cell.chars().count();
                let last = c + 1 == line.len();
                match self.align[c] {
                    Align::Right => {
                        text.extend(std::iter::repeat_n(' ', pad));
                        text.push_str(cell);
                    }
                    Align::Left => {
                        text.push_str(cell);
                        if !last {
                            text.extend(std::iter::repeat_n(' ', pad));
                        }
                    }
                }
            }
            out.push_str(text.trim_end());
            out.push('\n');
        }
        out
    }

    /// The table in Markdown (GitHub's pipe tables), numbers right-aligned; `|` in a cell is
    /// escaped.
    pub fn markdown(&self) -> String {
        let line = |cells: &[String]| {
            let cells: Vec<String> = cells.iter().map(|c| c.replace('|', "\\|")).collect();
            format!("| {} |\n", cells.join(" | "))
        };
        let rule: Vec<&str> = self
            .align
            .iter()
            .map(|a| match a {
                Align::Left => "---",
                Align::Right => "---:",
            })
            .collect();
        let mut out = line(&self.headers);
        out.push_str(&format!("|{}|\n", rule.join("|")));
        for r in &self.rows {
            out.push_str(&line(r));
        }
        out
    }

    /// The table as CSV (RFC 4180): the headers, then one line per row; a cell holding a
    /// comma, a quote or a line break is quoted, its quotes doubled.
    pub fn csv(&self) -> String {
        let cell = |c: &String| {
            if c.contains([',', '"', '\n', '\r']) {
                format!("\"{}\"", c.replace('"', "\"\""))
            } else {
                c.clone()
            }
        };
        let mut out = String::new();
        for line in std::iter::once(&self.headers).chain(&self.rows) {
            let cells: Vec<String> = line.iter().map(cell).collect();
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        out
    }

    /// The rows as JSON objects keyed by the headers (in column order). A cell of an
    /// [`Align::Right`] column that reads as a finite number is a JSON number, every other
    /// cell a string (an empty cell `null`).
    pub fn json(&self) -> serde_json::Value {
        let rows = self.rows.iter().map(|r| {
            let object = self
                .headers
                .iter()
                .zip(r)
                .zip(&self.align)
                .map(|((h, c), a)| {
                    let value = match (c.parse::<i64>(), c.parse::<f64>()) {
                        _ if c.is_empty() => serde_json::Value::Null,
                        (Ok(i), _) if *a == Align::Right => serde_json::json!(i),
                        (_, Ok(x)) if *a == Align::Right && x.is_finite() => serde_json::json!(x),
                        _ => serde_json::Value::String(c.clone()),
                    };
                    (h.clone(), value)
                });
            serde_json::Value::Object(object.collect())
        });
        serde_json::Value::Array(rows.collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bands() -> Table {
        let mut t = Table::new([
            ("id", Align::Right),
            ("species", Align::Left),
            ("ω (1/turn)", Align::Right),
            ("lineage", Align::Left),
        ])
        .indent("  ");
        t.row(["1", "big", "0.25", "from 3"]);
        t.row(["12", "small", "10.5", ""]);
        t
    }

    #[test]
    fn columns_line_up_by_characters_and_no_line_ends_in_blanks() {
        let text = bands().text();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "  id  species  ω (1/turn)  lineage");
        assert_eq!(lines[1], "   1  big            0.25  from 3");
        assert_eq!(lines[2], "  12  small          10.5");
        for l in &lines {
            assert_eq!(l.trim_end(), *l);
        }
    }

    #[test]
    fn markdown_has_the_same_cells_numbers_right_aligned() {
        let md = bands().markdown();
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines[0], "| id | species | ω (1/turn) | lineage |");
        assert_eq!(lines[1], "|---:|---|---:|---|");
        assert_eq!(lines[2], "| 1 | big | 0.25 | from 3 |");
        assert_eq!(lines.len(), 4);
    }

    #[test]
    fn markdown_escapes_pipes_and_keeps_empty_cells() {
        let mut t = Table::plain(["a", "b", "c"]);
        t.row(["x|y", "", "z"]);
        assert_eq!(
            t.markdown(),
            "| a | b | c |\n|---|---|---|\n| x\\|y |  | z |\n"
        );
    }

    #[test]
    fn csv_quotes_only_what_needs_it() {
        let mut t = Table::plain(["name", "note"]);
        t.row(["A", "plain"]);
        t.row(["B, C", "say \"hi\""]);
        assert_eq!(t.csv(), "name,note\nA,plain\n\"B, C\",\"say \"\"hi\"\"\"\n");
    }

    #[test]
    fn json_has_numbers_only_in_numeric_columns() {
        let json = bands().json();
        assert_eq!(
            json[0],
            serde_json::json!({"id": 1, "species": "big", "ω (1/turn)": 0.25, "lineage": "from 3"})
        );
        assert_eq!(json[1]["lineage"], serde_json::Value::Null);
        let mut t = Table::new([("n", Align::Right)]);
        t.row(["-"]);
        t.row(["inf"]);
        assert_eq!(t.json(), serde_json::json!([{"n": "-"}, {"n": "inf"}]));
    }

    #[test]
    fn short_rows_are_padded_and_long_ones_kept_in_the_last_column() {
        let mut t = Table::new([("a", Align::Left), ("b", Align::Left)]);
        t.row(["x"]);
        t.row(["p", "q", "r"]);
        assert_eq!(t.text(), "a  b\nx\np  q r\n");
        assert_eq!(t.len(), 2);
    }
}
