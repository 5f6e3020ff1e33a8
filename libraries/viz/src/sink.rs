//! The one I/O piece: a foxglove context whose channels feed an MCAP file and the live WebSocket
//! server at once (each a sink of the same context: one `log` reaches both).
//!
//! Logging costs nothing while nobody listens: a channel with no sink returns before encoding, and
//! [`Foxglove::log`] does not even build a scene then. The tally is kept either way, so that a
//! viewer who connects mid-episode sees the episode's figures so far.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;

use foxglove::messages::{Event, SceneUpdate};
use foxglove::{Channel, Context, McapWriterHandle, WebSocketServer, WebSocketServerHandle};
use swarmbridge_sim::recording::{Frame, Header};

use crate::VizError;
use crate::messages::{self, BLOCKS, SCALARS, SCENE, block_event, scene_update, topic};
use crate::scene::View;
use crate::tally::{Scalars, Tally};

/// The name of the MCAP metadata record that holds the recording's header.
pub const HEADER_METADATA: &str = "swarmbridge-recording";

/// The channels of one arena.
struct ArenaChannels {
    scene: Channel<SceneUpdate>,
    blocks: Channel<Event>,
    scalars: Channel<Scalars>,
}

/// A recording's frames, logged to Foxglove's channels.
pub struct Foxglove {
    context: Arc<Context>,
    view: View,
    tally: Tally,
    arenas: Vec<ArenaChannels>,
    mcap: Option<McapWriterHandle<BufWriter<File>>>,
    server: Option<WebSocketServerHandle>,
}

impl Foxglove {
    /// The channels of every arena of a recording with this header, with no sink yet.
    pub fn new(header: &Header) -> Result<Self, VizError> {
        let context = Context::new();
        let arenas = (0..header.experiment.run.arenas)
            .map(|a| {
                let a = u16::try_from(a).unwrap_or(u16::MAX);
                ArenaChannels {
                    scene: context.channel_builder(topic(a, SCENE)).build(),
                    blocks: context.channel_builder(topic(a, BLOCKS)).build(),
                    scalars: context.channel_builder(topic(a, SCALARS)).build(),
                }
            })
            .collect();
        Ok(Self {
            context,
            view: View::new(header)?,
            tally: Tally::new(),
            arenas,
            mcap: None,
            server: None,
        })
    }

    /// Records every channel to an MCAP file at `path` (created, or replaced), with the header as
    /// the metadata record [`HEADER_METADATA`] (`{"header": <its JSON>}`).
    pub fn record(&mut self, path: &Path, header: &Header) -> Result<(), VizError> {
        let file = BufWriter::new(File::create(path)?);
        let mcap = self.context.mcap_writer().create(file)?;
        let json = serde_json::to_string(header).map_err(std::io::Error::other)?;
        mcap.write_metadata(
            HEADER_METADATA,
            BTreeMap::from([("header".to_owned(), json)]),
        )?;
        self.mcap = Some(mcap);
        Ok(())
    }

    /// Serves every channel over Foxglove's WebSocket protocol at `addr` (port 0: any free one);
    /// returns the address it listens on. Needs a tokio runtime.
    pub async fn serve(&mut self, addr: SocketAddr) -> Result<SocketAddr, VizError> {
        let server = WebSocketServer::new()
            .name(format!("swarmbridge {}", self.view.experiment))
            .bind(addr.ip().to_string(), addr.port())
            .context(&self.context)
            .start()
            .await?;
        let bound = SocketAddr::new(addr.ip(), server.port());
        self.server = Some(server);
        Ok(bound)
    }

    /// Logs a frame: its scene, the filter blocks it reveals and, if it ends a decision step,
    /// the step's scalars. A frame of an arena the header does not have is dropped with a warning.
    pub fn log(&mut self, frame: &Frame) {
        let observed = self.tally.observe(frame);
        let Some(channels) = self.arenas.get(usize::from(frame.arena)) else {
            tracing::warn!(
                arena = frame.arena,
                "a frame of an unknown arena; not logged"
            );
            return;
        };
        let wanted = channels.scene.has_sinks()
            || (channels.blocks.has_sinks() && !observed.new_blocks.is_empty());
        if wanted {
            let snapshot = self.view.snapshot(frame);
            let ns = messages::nanos(snapshot.time_s);
            if channels.scene.has_sinks() {
                channels
                    .scene
                    .log_with_time(&scene_update(&self.view, &snapshot), ns);
            }
            for &agent in &observed.new_blocks {
                channels
                    .blocks
                    .log_with_time(&block_event(&self.view, &snapshot, agent), ns);
            }
        }
        if let Some(scalars) = &observed.scalars {
            channels
                .scalars
                .log_with_time(scalars, messages::nanos(self.view.time_s(frame)));
        }
    }

    /// Viewers connected to the live server.
    pub fn viewers(&self) -> usize {
        self.server
            .as_ref()
            .map_or(0, WebSocketServerHandle::client_count)
    }

    /// Finishes the MCAP file (its summary and indexes) and stops the server.
    pub fn close(self) -> Result<(), VizError> {
        if let Some(server) = self.server {
            // The server's tasks end with the runtime; nothing here waits for viewers.
            drop(server.stop());
        }
        if let Some(mcap) = self.mcap {
            mcap.close()?.flush()?;
        }
        Ok(())
    }
}
