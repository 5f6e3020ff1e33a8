//! What the world records and serves as it runs (DESIGN §6): recordings, JSON lines
//! (docs/recording.md, the audit's format) or MCAP for Foxglove, and the live view over Foxglove's
//! WebSocket protocol. Every output gets the same frames, at one rate.

use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use swarmbridge_sim::recording::{Header, RecordEvery, RecordingWriter};
use swarmbridge_viz::Foxglove;

use crate::runner::ArenaRunner;

/// Where and how often the world records its arenas, and where it serves them live.
#[derive(Debug, Clone, Default)]
pub struct RecordTo {
    /// Recordings to write (each created, or replaced), in the [`Format`] of its name.
    pub paths: Vec<PathBuf>,
    /// The frame rate of every recording and of the live view.
    pub every: RecordEvery,
    /// Serve the live view for Foxglove at this address.
    pub foxglove: Option<SocketAddr>,
}

impl RecordTo {
    /// Nothing to record or serve.
    pub fn is_empty(&self) -> bool {
        self.paths.is_empty() && self.foxglove.is_none()
    }
}

/// A recording's file format, by its name's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.mcap`: MCAP with Foxglove's schemas (`swarmbridge_viz::messages`).
    Mcap,
    /// Anything else: JSON lines (docs/recording.md).
    JsonLines,
}

impl Format {
    /// The format of a recording named `path`.
    pub fn of(path: &Path) -> Self {
        match path.extension() {
            Some(ext) if ext.eq_ignore_ascii_case("mcap") => Self::Mcap,
            _ => Self::JsonLines,
        }
    }
}

/// The open outputs.
pub(crate) struct Recorder {
    json: Vec<(RecordingWriter<BufWriter<File>>, PathBuf)>,
    /// The MCAP files and the live server: one foxglove context.
    foxglove: Option<Foxglove>,
}

impl Recorder {
    /// Opens every output of `to` for a recording with this header.
    pub(crate) async fn create(to: &RecordTo, header: &Header) -> Result<Self> {
        let mut json = Vec::new();
        let mut foxglove = None;
        for path in &to.paths {
            match Format::of(path) {
                Format::JsonLines => {
                    let file = File::create(path)
                        .with_context(|| format!("creating the recording {}", path.display()))?;
                    let writer = RecordingWriter::new(BufWriter::new(file), header)
                        .with_context(|| format!("writing {}", path.display()))?;
                    json.push((writer, path.clone()));
                }
                Format::Mcap => open(&mut foxglove, header)?
                    .record(path, header)
                    .with_context(|| format!("creating the recording {}", path.display()))?,
            }
        }
        if let Some(addr) = to.foxglove {
            let bound = open(&mut foxglove, header)?
                .serve(addr)
                .await
                .with_context(|| format!("serving the live view on {addr}"))?;
            tracing::info!(
                %bound,
                "live view for Foxglove: open a Foxglove WebSocket connection to ws://{bound}"
            );
        }
        Ok(Self { json, foxglove })
    }

    /// Writes the frames the arenas kept. Plain blocking writes on the runtime's thread: they go
    /// to buffers, and the world's loop is the only task of this process that could wait.
    pub(crate) fn write(&mut self, runners: &mut [ArenaRunner]) -> Result<()> {
        for frame in runners.iter_mut().flat_map(ArenaRunner::take_frames) {
            for (writer, path) in &mut self.json {
                writer
                    .write(&frame)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            if let Some(f) = &mut self.foxglove {
                f.log(&frame);
            }
        }
        Ok(())
    }

    /// Writes what is left and closes every output.
    pub(crate) fn finish(mut self, runners: &mut [ArenaRunner]) -> Result<()> {
        self.write(runners)?;
        for (mut writer, path) in self.json {
            writer
                .flush()
                .with_context(|| format!("writing {}", path.display()))?;
        }
        self.foxglove
            .map_or(Ok(()), Foxglove::close)
            .context("finishing the MCAP recording")
    }
}

fn open<'a>(foxglove: &'a mut Option<Foxglove>, header: &Header) -> Result<&'a mut Foxglove> {
    if foxglove.is_none() {
        *foxglove = Some(Foxglove::new(header).context("designing the recording's UAV model")?);
    }
    foxglove
        .as_mut()
        .context("the foxglove outputs were just opened")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_extension_chooses_the_format() {
        assert_eq!(Format::of(Path::new("runs/a.mcap")), Format::Mcap);
        assert_eq!(Format::of(Path::new("A.MCAP")), Format::Mcap);
        assert_eq!(Format::of(Path::new("a.jsonl")), Format::JsonLines);
        assert_eq!(Format::of(Path::new("mcap")), Format::JsonLines);
    }
}
