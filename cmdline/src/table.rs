//! The one table writer: the aligned text tables the binaries print (`granrot-bands`'
//! tracks, `granrot-sweep status`, `granrot-sim bench`) and the Markdown tables the reports
//! write, from the same rows. Widths are counted in characters, so that names with `Ω` or
//! `γ` line up; the last column is not padded, so no line ends in blanks.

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

    /// The table in Markdown (GitHub's pipe tables), numbers right-aligned.
    pub fn markdown(&self) -> String {
        let line = |cells: &[String]| {
            let cells: Vec<String> = cells.iter().map(|c| c.replace('|', "\\|")).collect();
            format!("| {} |\n", cells.join(" | "))
        };
        let rule: Vec<String> = self
            .align
            .iter()
            .map(|a| match a {
                Align::Left => "---".to_string(),
                Align::Right => "---:".to_string(),
            })
            .collect();
        let mut out = line(&self.headers);
        out.push_str(&format!("|{}|\n", rule.join("|")));
        for r in &self.rows {
            out.push_str(&line(r));
        }
        out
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
    fn short_rows_are_padded_and_long_ones_kept_in_the_last_column() {
        let mut t = Table::new([("a", Align::Left), ("b", Align::Left)]);
        t.row(["x"]);
        t.row(["p", "q", "r"]);
        assert_eq!(t.text(), "a  b\nx\np  q r\n");
        assert_eq!(t.len(), 2);
    }
}
