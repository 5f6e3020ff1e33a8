//! TensorBoard event files, written directly: TFRecord framing (`record`) around hand-encoded
//! `Event` protobufs (`event`).
//!
//! Each [`EventWriter`] starts a new file, never appends: TensorBoard reads every events file in a
//! directory, in name order, so a resumed run simply adds a file, and a file cut short by a killed
//! process only loses its last record.

mod event;
mod record;

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::DashboardError;

/// The event format TensorBoard expects in a file's first record.
const FILE_VERSION: &str = "brain.Event:2";

/// How many `.N` suffixes to try when another writer took the same name within the same second.
const MAX_NAME_ATTEMPTS: u32 = 1000;

/// Appends scalars to one new TensorBoard events file. Writes are buffered; [`flush`] makes them
/// visible to a running TensorBoard, and dropping the writer flushes too.
///
/// [`flush`]: EventWriter::flush
#[derive(Debug)]
pub struct EventWriter {
    path: PathBuf,
    out: BufWriter<File>,
    /// Reused encoding buffer: one allocation for the life of the writer, not one per scalar.
    scratch: Vec<u8>,
}

impl EventWriter {
    /// Creates `dir` if needed and a new file
    /// `events.out.tfevents.<unix_secs>.<hostname>.<pid>.swarmbridge` in it, starting with the
    /// file-version event.
    pub fn create(dir: impl AsRef<Path>) -> Result<Self, DashboardError> {
        let dir = dir.as_ref();
        fs::create_dir_all(dir).map_err(DashboardError::io("create directory", dir))?;
        let wall_time = crate::unix_time_now();
        let (path, file) = create_new_events_file(dir, wall_time as u64)?;
        let mut writer = Self {
            path,
            out: BufWriter::new(file),
            scratch: Vec::new(),
        };
        event::file_version_event(&mut writer.scratch, wall_time, FILE_VERSION);
        writer.write_scratch()?;
        Ok(writer)
    }

    /// Records `value` of `tag` at `step`. TensorBoard keeps scalars as 32-bit floats, so the
    /// value is rounded to `f32`; `wall_time` is seconds since the Unix epoch.
    pub fn add_scalar(
        &mut self,
        tag: &str,
        step: u64,
        value: f64,
        wall_time: f64,
    ) -> Result<(), DashboardError> {
        event::scalar_event(&mut self.scratch, wall_time, step, tag, value as f32);
        self.write_scratch()
    }

    /// Hands buffered records to the operating system, so TensorBoard sees them and a crash
    /// after this loses none of them.
    pub fn flush(&mut self) -> Result<(), DashboardError> {
        self.out
            .flush()
            .map_err(DashboardError::io("write", &self.path))
    }

    /// The events file this writer appends to.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn write_scratch(&mut self) -> Result<(), DashboardError> {
        record::write_record(&mut self.out, &self.scratch)
            .map_err(DashboardError::io("write", &self.path))
    }
}

/// Creates the file under TensorBoard's naming convention. Two writers in the same second of the
/// same process (a quick restart, a test) would collide, so the later one gets a `.N` suffix,
/// which also sorts after the first, keeping name order chronological.
fn create_new_events_file(dir: &Path, unix_secs: u64) -> Result<(PathBuf, File), DashboardError> {
    let base = format!(
        "events.out.tfevents.{unix_secs}.{}.{}.swarmbridge",
        hostname(),
        std::process::id()
    );
    for attempt in 0..MAX_NAME_ATTEMPTS {
        let path = match attempt {
            0 => dir.join(&base),
            n => dir.join(format!("{base}.{n}")),
        };
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(file) => return Ok((path, file)),
            Err(err) if err.kind() == io::ErrorKind::AlreadyExists => {}
            Err(err) => return Err(DashboardError::io("create", &path)(err)),
        }
    }
    let err = io::Error::new(
        io::ErrorKind::AlreadyExists,
        format!("{MAX_NAME_ATTEMPTS} files of this name already exist"),
    );
    Err(DashboardError::io("create", &dir.join(base))(err))
}

/// The machine's name for the file name, so event files copied together from several machines
/// stay apart. Without `libc`, Linux's `/proc` is the source; elsewhere the shell's `HOSTNAME`.
fn hostname() -> String {
    let raw = fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_default();
    let name: String = raw
        .trim()
        .chars()
        .map(|c| match c {
            'a'..='z' | 'A'..='Z' | '0'..='9' | '-' | '_' | '.' => c,
            _ => '_',
        })
        .collect();
    if name.is_empty() {
        "localhost".to_owned()
    } else {
        name
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::TempDir;

    fn events_files(dir: &Path) -> Vec<PathBuf> {
        let mut files: Vec<PathBuf> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        files
    }

    #[test]
    fn file_is_named_for_tensorboard_and_starts_with_the_version() {
        let tmp = TempDir::new("tb-name");
        let dir = tmp.path().join("nested/tensorboard");
        let mut writer = EventWriter::create(&dir).unwrap();
        writer.add_scalar("train/loss", 7, 0.5, 1.0e9).unwrap();
        writer.flush().unwrap();

        let name = writer
            .path()
            .file_name()
            .unwrap()
            .to_str()
            .unwrap()
            .to_owned();
        let parts: Vec<&str> = name.split('.').collect();
        assert!(name.starts_with("events.out.tfevents."), "{name}");
        assert!(
            name.ends_with(&format!(".{}.swarmbridge", std::process::id())),
            "{name}"
        );
        assert!(parts[3].parse::<u64>().unwrap() > 1_600_000_000, "{name}");

        let records = record::read_records(&fs::read(writer.path()).unwrap());
        assert_eq!(records.len(), 2);
        assert!(records[0].ends_with(b"\x1a\x0dbrain.Event:2"));
        let mut expected = Vec::new();
        event::scalar_event(&mut expected, 1.0e9, 7, "train/loss", 0.5);
        assert_eq!(records[1], expected);
    }

    #[test]
    fn a_second_writer_adds_a_later_file() {
        let tmp = TempDir::new("tb-resume");
        let first = EventWriter::create(tmp.path()).unwrap().path().to_owned();
        let second = EventWriter::create(tmp.path()).unwrap().path().to_owned();
        assert_ne!(first, second);
        assert_eq!(events_files(tmp.path()), {
            let mut both = vec![first.clone(), second.clone()];
            both.sort();
            both
        });
        // Same second: the suffix sorts after the plain name. Next second: the time does.
        assert!(second > first, "{second:?} <= {first:?}");
    }

    #[test]
    fn drop_flushes() {
        let tmp = TempDir::new("tb-drop");
        let path = {
            let mut writer = EventWriter::create(tmp.path()).unwrap();
            for step in 0..100 {
                writer
                    .add_scalar("episode/return", step, -1.5, 2.0e9)
                    .unwrap();
            }
            writer.path().to_owned()
        };
        assert_eq!(record::read_records(&fs::read(path).unwrap()).len(), 101);
    }

    #[test]
    fn hostname_is_file_name_safe() {
        let name = hostname();
        assert!(!name.is_empty());
        assert!(
            !name.contains('/') && !name.contains(char::is_whitespace),
            "{name}"
        );
    }
}
