//! The event files read back by TensorBoard's own reader (`scripts/read_tensorboard.py`), so the
//! hand-written TFRecord framing and protobuf encoding are checked against the real consumer, not
//! against our own idea of the format. Needs `SWARMBRIDGE_PYTHON`, which `scripts/setup.sh`
//! installs and exports; the test fails rather than skips without it.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use swarmbridge_dashboard::{Dashboard, EventWriter, read_metrics, tags};

/// A fresh directory under the system's temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!(
            "swarmbridge-dashboard-it-{name}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// What TensorBoard read: tag → [(step, value)].
type Read = BTreeMap<String, Vec<(u64, f64)>>;

fn read_with_tensorboard(dir: &Path) -> Read {
    let python = std::env::var_os("SWARMBRIDGE_PYTHON").unwrap_or_else(|| {
        panic!(
            "SWARMBRIDGE_PYTHON is not set: source scripts/setup.sh first \
             (`. scripts/setup.sh`), which installs TensorBoard and exports it"
        )
    });
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/read_tensorboard.py");
    let output = Command::new(&python)
        .arg(&script)
        .arg(dir)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python:?} {}: {e}", script.display()));
    assert!(
        output.status.success(),
        "{} failed ({}):\n{}",
        script.display(),
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "bad output ({e}): {}",
            String::from_utf8_lossy(&output.stdout)
        )
    })
}

/// Every expected scalar is there, at its step, with its value rounded to f32 as TensorBoard
/// stores it, and nothing else.
fn assert_read(read: &Read, expected: &[(&str, u64, f64)]) {
    let mut want: BTreeMap<String, Vec<(u64, f64)>> = BTreeMap::new();
    for &(tag, step, value) in expected {
        want.entry(tag.to_owned()).or_default().push((step, value));
    }
    assert_eq!(
        read.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>(),
        "tags"
    );
    for (tag, want) in &want {
        let got = &read[tag];
        assert_eq!(got.len(), want.len(), "{tag}: {got:?}");
        for (&(got_step, got_value), &(step, value)) in got.iter().zip(want) {
            assert_eq!(got_step, step, "{tag}");
            assert_eq!(
                (got_value as f32).to_bits(),
                (value as f32).to_bits(),
                "{tag} at {step}: {got_value} != {value}"
            );
        }
    }
}

#[test]
fn tensorboard_reads_every_scalar_of_a_resumed_run() {
    let tmp = TempDir::new("events");
    let dir = tmp.0.join("events");
    let first: [(&str, u64, f64); 5] = [
        (tags::EPISODE_RETURN, 0, -12.5),
        (tags::TRAIN_LOSS, 1, 0.1),
        (tags::EPISODE_RETURN, 250_000, std::f64::consts::PI),
        (tags::TRAIN_LOSS, 2, 1e-7),
        (tags::TRAIN_LOSS, 3, 123_456_789.0),
    ];
    // The resumed process: a new writer, a new file, later steps.
    let second: [(&str, u64, f64); 3] = [
        (tags::EPISODE_RETURN, 500_000, 7.0),
        (tags::TRAIN_LOSS, 4, 0.0),
        (tags::TRAIN_LOSS, 10_000_000_000, -2.5),
    ];
    for part in [&first[..], &second[..]] {
        let mut writer = EventWriter::create(&dir).unwrap();
        for &(tag, step, value) in part {
            writer
                .add_scalar(tag, step, value, 1.7e9 + step as f64)
                .unwrap();
        }
        writer.flush().unwrap();
    }
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        2,
        "one file per writer"
    );

    let all: Vec<_> = first.iter().chain(&second).copied().collect();
    assert_read(&read_with_tensorboard(&dir), &all);
}

#[test]
fn tensorboard_and_the_metrics_log_agree() {
    let tmp = TempDir::new("dashboard");
    let run = tmp.0.join("run");
    let (metrics, events) = (run.join("metrics.jsonl"), run.join("tensorboard"));
    let logged: [(&str, u64, f64); 4] = [
        (tags::EPISODE_COVERAGE, 0, 50.14),
        (tags::TRANSITIONS_DROPPED, 0, 0.0),
        (tags::EPISODE_COVERAGE, 1, 61.5),
        ("a tag with spaces/ü", 2, -0.75),
    ];
    for part in logged.chunks(2) {
        // Dropped without an explicit flush: the drop must flush both outputs.
        let mut dash = Dashboard::create(&metrics, &events).unwrap();
        for &(tag, step, value) in part {
            dash.scalar(tag, step, value).unwrap();
        }
    }
    assert_read(&read_with_tensorboard(&events), &logged);

    let log = read_metrics(&metrics).unwrap();
    let log: Vec<(&str, u64, u64)> = log
        .iter()
        .map(|s| (s.tag.as_str(), s.step, s.value.to_bits()))
        .collect();
    let want: Vec<(&str, u64, u64)> = logged
        .iter()
        .map(|&(t, s, v)| (t, s, v.to_bits()))
        .collect();
    assert_eq!(log, want, "the metrics log keeps full f64 precision");
}
