//! One handle for both outputs of a run.

use std::fs;
use std::path::Path;

use crate::{DashboardError, EventWriter, MetricsLog};

/// Logs every scalar of a run twice: to a metrics log (JSON lines), the exact record the report
/// reads, and to a folder of TensorBoard event files, to watch the run live. Writes are buffered; call
/// [`flush`](Dashboard::flush) at natural points (end of an episode); dropping flushes too.
#[derive(Debug)]
pub struct Dashboard {
    metrics: MetricsLog,
    events: EventWriter,
}

impl Dashboard {
    /// Appends to the metrics log `metrics` and starts a new events file in `events_dir`
    /// (creating the folders they need), so a resumed run continues both.
    pub fn create(
        metrics: impl AsRef<Path>,
        events_dir: impl AsRef<Path>,
    ) -> Result<Self, DashboardError> {
        let metrics = metrics.as_ref();
        if let Some(dir) = metrics.parent().filter(|d| !d.as_os_str().is_empty()) {
            fs::create_dir_all(dir).map_err(DashboardError::io("create directory", dir))?;
        }
        Ok(Self {
            metrics: MetricsLog::open_append(metrics)?,
            events: EventWriter::create(events_dir.as_ref())?,
        })
    }

    /// Records `value` of `tag` at `step`, stamped with the system clock.
    pub fn scalar(&mut self, tag: &str, step: u64, value: f64) -> Result<(), DashboardError> {
        let wall_time = crate::unix_time_now();
        self.metrics.add_scalar(tag, step, value, wall_time)?;
        self.events.add_scalar(tag, step, value, wall_time)
    }

    /// Hands everything buffered to the operating system.
    pub fn flush(&mut self) -> Result<(), DashboardError> {
        self.metrics.flush()?;
        self.events.flush()
    }

    /// The metrics log.
    pub fn metrics_path(&self) -> &Path {
        self.metrics.path()
    }

    /// The events file this run writes.
    pub fn events_path(&self) -> &Path {
        self.events.path()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::TempDir;
    use crate::{read_metrics, tags};

    #[test]
    fn writes_both_and_resumes_both() {
        let tmp = TempDir::new("dashboard");
        let run = tmp.path().join("run");
        let (metrics, events) = (run.join("metrics.jsonl"), run.join("tensorboard"));
        let before = crate::unix_time_now();
        {
            let mut dash = Dashboard::create(&metrics, &events).unwrap();
            dash.scalar(tags::EPISODE_RETURN, 0, -4.0).unwrap();
            dash.flush().unwrap();
            dash.scalar(tags::TRAIN_LOSS, 10, 0.5).unwrap();
        }
        let mut dash = Dashboard::create(&metrics, &events).unwrap();
        dash.scalar(tags::EPISODE_RETURN, 1, 2.0).unwrap();
        assert_eq!(dash.metrics_path(), metrics);
        assert!(dash.events_path().starts_with(&events));
        drop(dash);

        let back = read_metrics(&metrics).unwrap();
        let got: Vec<(&str, u64)> = back.iter().map(|s| (s.tag.as_str(), s.step)).collect();
        assert_eq!(
            got,
            [
                (tags::EPISODE_RETURN, 0),
                (tags::TRAIN_LOSS, 10),
                (tags::EPISODE_RETURN, 1)
            ]
        );
        assert!(back.iter().all(|s| s.wall_time >= before));
        assert_eq!(fs::read_dir(&events).unwrap().count(), 2);
    }
}
