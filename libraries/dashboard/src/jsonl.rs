//! The metrics log: one JSON object per line, `{"step":…,"wall_time":…,"tag":"…","value":…}`.
//!
//! Lines because a killed process can only leave its last line incomplete, and everything before
//! it stays readable; appending because a resumed run continues its own history in the same file.
//! JSON has no NaN or infinity, so a non-finite value (a diverged loss) is written as `null` and
//! read back as NaN: the record is kept rather than refused.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize};

use crate::DashboardError;

/// One logged value, as read back from a metrics log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scalar {
    /// The step it was logged at (environment steps, gradient steps or episodes, per tag).
    pub step: u64,
    /// Seconds since the Unix epoch when it was logged.
    pub wall_time: f64,
    /// The metric name, one of [`crate::tags`] for the processes of swarmbridge.
    pub tag: String,
    /// The value; NaN where a non-finite value was logged.
    #[serde(deserialize_with = "null_as_nan")]
    pub value: f64,
}

/// The record as written, borrowing the tag so that logging does not allocate.
#[derive(Serialize)]
struct Line<'a> {
    step: u64,
    wall_time: f64,
    tag: &'a str,
    value: f64,
}

fn null_as_nan<'de, D: Deserializer<'de>>(deserializer: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(deserializer)?.unwrap_or(f64::NAN))
}

/// Appends scalars to a metrics log. Writes are buffered; [`flush`] hands them to the operating
/// system, and dropping the log flushes too.
///
/// [`flush`]: MetricsLog::flush
#[derive(Debug)]
pub struct MetricsLog {
    path: PathBuf,
    out: BufWriter<File>,
    /// Reused line buffer: one allocation for the life of the log, not one per scalar.
    line: Vec<u8>,
}

impl MetricsLog {
    /// Opens `path` for appending, creating it if needed (its directory must exist). A final line
    /// left incomplete by a killed process is cut off first: appending after it would glue the
    /// next record to it and turn a tolerated truncation into a corrupt line.
    pub fn open_append(path: impl AsRef<Path>) -> Result<Self, DashboardError> {
        let path = path.as_ref().to_path_buf();
        let mut file = OpenOptions::new()
            .read(true)
            .append(true)
            .create(true)
            .open(&path)
            .map_err(DashboardError::io("open", &path))?;
        end_on_line_boundary(&mut file).map_err(DashboardError::io("repair", &path))?;
        Ok(Self {
            path,
            out: BufWriter::new(file),
            line: Vec::new(),
        })
    }

    /// Records `value` of `tag` at `step`; `wall_time` is seconds since the Unix epoch.
    pub fn add_scalar(
        &mut self,
        tag: &str,
        step: u64,
        value: f64,
        wall_time: f64,
    ) -> Result<(), DashboardError> {
        self.line.clear();
        let line = Line {
            step,
            wall_time,
            tag,
            value,
        };
        serde_json::to_writer(&mut self.line, &line).map_err(|source| DashboardError::Encode {
            tag: tag.to_owned(),
            path: self.path.clone(),
            source,
        })?;
        self.line.push(b'\n');
        self.out
            .write_all(&self.line)
            .map_err(DashboardError::io("write", &self.path))
    }

    /// Hands buffered lines to the operating system, so readers see them and a crash after this
    /// loses none of them.
    pub fn flush(&mut self) -> Result<(), DashboardError> {
        self.out
            .flush()
            .map_err(DashboardError::io("write", &self.path))
    }

    /// The file this log appends to.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Makes the file end with a newline (or be empty). An unterminated last line that is a whole
/// record only lost its newline and gets one; anything else is the torn write of a killed process
/// and is truncated away, as [`read_metrics`] would skip it anyway.
fn end_on_line_boundary(file: &mut File) -> io::Result<()> {
    let len = file.metadata()?.len();
    let start = last_line_start(file, len)?;
    if start == len {
        return Ok(());
    }
    let mut tail = Vec::new();
    file.seek(SeekFrom::Start(start))?;
    file.read_to_end(&mut tail)?;
    if serde_json::from_slice::<Scalar>(&tail).is_ok() {
        file.write_all(b"\n")
    } else {
        file.set_len(start)
    }
}

/// Offset just past the file's last newline (0 if none), read backwards in small chunks so that
/// opening a long log does not read all of it.
fn last_line_start(file: &mut File, len: u64) -> io::Result<u64> {
    const CHUNK: u64 = 4096;
    let mut buf = [0u8; CHUNK as usize];
    let mut end = len;
    while end > 0 {
        let start = end.saturating_sub(CHUNK);
        let chunk = &mut buf[..(end - start) as usize];
        file.seek(SeekFrom::Start(start))?;
        file.read_exact(chunk)?;
        if let Some(i) = chunk.iter().rposition(|&b| b == b'\n') {
            return Ok(start + i as u64 + 1);
        }
        end = start;
    }
    Ok(0)
}

/// Reads a whole metrics log, in file order. A final line without its newline that does not parse
/// is skipped (the torn write of a killed process); a bad line anywhere else is an error naming
/// it, since that is corruption, not an interrupted write. Blank lines are skipped.
pub fn read_metrics(path: impl AsRef<Path>) -> Result<Vec<Scalar>, DashboardError> {
    let path = path.as_ref();
    let bytes = fs::read(path).map_err(DashboardError::io("read", path))?;
    // After a final newline the last piece is empty and skipped, so only a torn line is `last`.
    let last = bytes.split(|&b| b == b'\n').count() - 1;
    let mut scalars = Vec::new();
    for (i, line) in bytes.split(|&b| b == b'\n').enumerate() {
        if line.trim_ascii().is_empty() {
            continue;
        }
        match serde_json::from_slice::<Scalar>(line) {
            Ok(scalar) => scalars.push(scalar),
            Err(_) if i == last => {}
            Err(source) => {
                return Err(DashboardError::BadLine {
                    path: path.to_path_buf(),
                    line: i + 1,
                    source,
                });
            }
        }
    }
    Ok(scalars)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::TempDir;

    fn scalar(step: u64, tag: &str, value: f64) -> Scalar {
        Scalar {
            step,
            wall_time: 1.7e9 + step as f64,
            tag: tag.to_owned(),
            value,
        }
    }

    fn write(path: &Path, scalars: &[Scalar]) {
        let mut log = MetricsLog::open_append(path).unwrap();
        for s in scalars {
            log.add_scalar(&s.tag, s.step, s.value, s.wall_time)
                .unwrap();
        }
        log.flush().unwrap();
    }

    #[test]
    fn lines_have_the_documented_shape() {
        let tmp = TempDir::new("jsonl-shape");
        let path = tmp.path().join("metrics.jsonl");
        write(&path, &[scalar(3, "train/loss", 0.25)]);
        assert_eq!(
            fs::read_to_string(&path).unwrap(),
            "{\"step\":3,\"wall_time\":1700000003.0,\"tag\":\"train/loss\",\"value\":0.25}\n"
        );
    }

    #[test]
    fn reopening_appends_and_reads_back_in_order() {
        let tmp = TempDir::new("jsonl-append");
        let path = tmp.path().join("metrics.jsonl");
        let first = [
            scalar(0, "episode/return", -3.5),
            scalar(1, "a \"quoted\" tag", 1e-9),
        ];
        let second = [
            scalar(2, "episode/return", 12.0),
            scalar(u64::MAX, "π/ü", f64::MAX),
        ];
        write(&path, &first);
        write(&path, &second);
        let all: Vec<Scalar> = first.iter().chain(&second).cloned().collect();
        assert_eq!(read_metrics(&path).unwrap(), all);
    }

    #[test]
    fn non_finite_values_read_back_as_nan() {
        let tmp = TempDir::new("jsonl-nan");
        let path = tmp.path().join("metrics.jsonl");
        write(
            &path,
            &[
                scalar(0, "train/loss", f64::NAN),
                scalar(1, "train/loss", f64::INFINITY),
            ],
        );
        let back = read_metrics(&path).unwrap();
        assert_eq!(back.len(), 2);
        assert!(back.iter().all(|s| s.value.is_nan()));
    }

    #[test]
    fn a_torn_final_line_is_skipped_then_cut_on_resume() {
        let tmp = TempDir::new("jsonl-torn");
        let path = tmp.path().join("metrics.jsonl");
        write(&path, &[scalar(0, "x", 1.0), scalar(1, "x", 2.0)]);
        let mut bytes = fs::read(&path).unwrap();
        bytes.truncate(bytes.len() - 10);
        fs::write(&path, &bytes).unwrap();
        assert_eq!(read_metrics(&path).unwrap(), vec![scalar(0, "x", 1.0)]);

        write(&path, &[scalar(1, "x", 3.0)]);
        assert_eq!(
            read_metrics(&path).unwrap(),
            vec![scalar(0, "x", 1.0), scalar(1, "x", 3.0)]
        );
    }

    #[test]
    fn a_whole_record_missing_its_newline_is_kept() {
        let tmp = TempDir::new("jsonl-nonl");
        let path = tmp.path().join("metrics.jsonl");
        write(&path, &[scalar(0, "x", 1.0)]);
        let mut bytes = fs::read(&path).unwrap();
        bytes.pop();
        fs::write(&path, &bytes).unwrap();
        assert_eq!(read_metrics(&path).unwrap(), vec![scalar(0, "x", 1.0)]);

        write(&path, &[scalar(1, "x", 2.0)]);
        assert_eq!(
            read_metrics(&path).unwrap(),
            vec![scalar(0, "x", 1.0), scalar(1, "x", 2.0)]
        );
    }

    #[test]
    fn a_long_torn_line_is_found_across_chunks() {
        let tmp = TempDir::new("jsonl-long");
        let path = tmp.path().join("metrics.jsonl");
        write(&path, &[scalar(0, "x", 1.0)]);
        let mut bytes = fs::read(&path).unwrap();
        bytes.extend_from_slice(b"{\"step\":1,\"tag\":\"");
        bytes.extend(std::iter::repeat_n(b'y', 10_000));
        fs::write(&path, &bytes).unwrap();
        write(&path, &[scalar(2, "x", 2.0)]);
        assert_eq!(
            read_metrics(&path).unwrap(),
            vec![scalar(0, "x", 1.0), scalar(2, "x", 2.0)]
        );
    }

    #[test]
    fn a_bad_line_elsewhere_is_an_error_naming_it() {
        let tmp = TempDir::new("jsonl-bad");
        let path = tmp.path().join("metrics.jsonl");
        write(&path, &[scalar(0, "x", 1.0)]);
        let mut text = fs::read_to_string(&path).unwrap();
        text.push_str("{\"step\":1,\"wall\n");
        text.push_str(&fs::read_to_string(&path).unwrap());
        fs::write(&path, &text).unwrap();
        let err = read_metrics(&path).unwrap_err();
        assert!(
            matches!(err, DashboardError::BadLine { line: 2, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("metrics.jsonl:2:"), "{err}");

        // A torn line that was followed by its newline was not torn by a kill: still an error.
        fs::write(&path, "{\"step\":1,\"wall\n").unwrap();
        assert!(matches!(
            read_metrics(&path),
            Err(DashboardError::BadLine { line: 1, .. })
        ));
    }

    #[test]
    fn empty_and_missing_files() {
        let tmp = TempDir::new("jsonl-empty");
        let path = tmp.path().join("metrics.jsonl");
        drop(MetricsLog::open_append(&path).unwrap());
        assert_eq!(read_metrics(&path).unwrap(), Vec::new());
        let missing = tmp.path().join("missing.jsonl");
        let err = read_metrics(&missing).unwrap_err();
        assert!(err.to_string().contains("missing.jsonl"), "{err}");
        let no_dir = tmp.path().join("no/such/dir/metrics.jsonl");
        assert!(matches!(
            MetricsLog::open_append(&no_dir),
            Err(DashboardError::Io { .. })
        ));
    }
}
