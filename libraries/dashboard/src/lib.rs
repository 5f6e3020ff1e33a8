//! Training dashboards: every process logs its scalars once, through [`Dashboard`], and gets both a
//! JSON-lines log ([`jsonl`]) that the `report` command and scripts read back, and TensorBoard
//! event files ([`tensorboard`]) to watch a run live. The metric names are fixed in [`tags`] so
//! that curves from different processes and runs line up. [`report`] turns runs into the Markdown
//! table and SVG curves of the results, and [`stats`] gives their confidence intervals and tests;
//! [`summary`] is a run's result file.
//!
//! Neither format needs a heavy dependency: the TensorBoard protobuf is encoded by hand (four
//! fields), and the charts are plain SVG text.

mod dashboard;
mod error;
pub mod jsonl;
pub mod report;
pub mod stats;
pub mod summary;
pub mod tags;
pub mod tensorboard;
#[cfg(test)]
mod test_util;

pub use dashboard::Dashboard;
pub use error::DashboardError;
pub use jsonl::{MetricsLog, Scalar, read_metrics};
pub use summary::RunSummary;
pub use tensorboard::EventWriter;

/// Seconds since the Unix epoch, as both formats record it. A clock set before 1970 gives 0 rather
/// than an error: a wrong timestamp on a metric is no reason to stop training.
pub(crate) fn unix_time_now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}
