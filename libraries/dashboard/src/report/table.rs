//! The comparison table of the results.

use std::fmt::Write as _;

/// One experiment's summary over its evaluation episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    /// The experiment's name.
    pub name: String,
    /// Episodes the statistics are over.
    pub episodes: usize,
    /// Coverage in percent (0–100), mean over episodes.
    pub coverage_mean: f64,
    /// Coverage in percent, population standard deviation over episodes.
    pub coverage_std: f64,
    /// Safety-filter interventions per episode, mean.
    pub interventions_mean: f64,
    /// Safety-filter interventions per episode, population standard deviation.
    pub interventions_std: f64,
    /// Audit incidences over all episodes.
    pub safety_violations: u64,
    /// Mean team return per episode.
    pub mean_return: f64,
}

const HEADER: &str = "| Experiment | Coverage (%) | Interventions / episode | Safety violations \
                      | Mean return | Episodes |\n|---|---:|---:|---:|---:|---:|\n";

/// A GitHub-flavoured Markdown table, one row per experiment in the given order, numbers
/// right-aligned with two decimals so that columns compare at a glance.
pub fn markdown_table(rows: &[TableRow]) -> String {
    let mut out = String::from(HEADER);
    for row in rows {
        // Writing into a String cannot fail.
        let _ = writeln!(
            out,
            "| {} | {:.2} ± {:.2} | {:.2} ± {:.2} | {} | {:.2} | {} |",
            cell(&row.name),
            row.coverage_mean,
            row.coverage_std,
            row.interventions_mean,
            row.interventions_std,
            row.safety_violations,
            row.mean_return,
            row.episodes,
        );
    }
    out
}

/// A name as one table cell: a `|` would end the cell and a newline the row.
fn cell(text: &str) -> String {
    text.replace('|', "\\|").replace(['\n', '\r'], " ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(name: &str) -> TableRow {
        TableRow {
            name: name.to_owned(),
            episodes: 10,
            coverage_mean: 50.1449,
            coverage_std: 12.716,
            interventions_mean: 3.0,
            interventions_std: 0.5,
            safety_violations: 0,
            mean_return: -1234.567,
        }
    }

    #[test]
    fn rows_in_order_with_two_decimals() {
        let table = markdown_table(&[row("filter on"), row("a|b\nc")]);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(
            lines,
            [
                "| Experiment | Coverage (%) | Interventions / episode | Safety violations | \
                 Mean return | Episodes |",
                "|---|---:|---:|---:|---:|---:|",
                "| filter on | 50.14 ± 12.72 | 3.00 ± 0.50 | 0 | -1234.57 | 10 |",
                "| a\\|b c | 50.14 ± 12.72 | 3.00 ± 0.50 | 0 | -1234.57 | 10 |",
            ]
        );
    }

    #[test]
    fn no_rows_is_just_the_header() {
        assert_eq!(markdown_table(&[]).lines().count(), 2);
    }
}
