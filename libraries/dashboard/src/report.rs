//! What `swarmbridge report` prints: a Markdown table comparing runs ([`table`]) and SVG learning
//! curves ([`chart`]). Both are plain text built here, with no plotting or templating crate, so a
//! report renders on GitHub and in any browser as it is.

pub mod chart;
pub mod series;
pub mod table;
mod ticks;

pub use chart::{banded_chart, line_chart};
pub use series::{Banded, Series, band_over_runs, binned, smooth};
pub use table::{TableRow, markdown_table};
