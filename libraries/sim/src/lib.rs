//! One arena's episodes, simulated in lockstep: the [`Episode`] core that the world process and
//! the in-process [`ReferenceRunner`] share, the reference runner itself (DESIGN §7's slot
//! heuristic and random policy measured without messaging, and DESIGN §8's "same arenas in one
//! process"), the [`recording`] of episodes, frame by frame, with its re-audit, and the team's
//! [`formation`] against its targets, read from a recording.
//!
//! No I/O of its own: recordings are read from and written to the caller's readers and writers.

pub mod episode;
pub mod formation;
pub mod recording;
pub mod reference;

pub use episode::{Episode, StepReport};
pub use formation::{Formation, FormationSummary, SeparationBin};
pub use recording::{
    EpisodeAudit, Frame, Header, RecordEvery, RecordingError, RecordingReader, RecordingWriter,
    StepEnd, reaudit,
};
pub use reference::ReferenceRunner;
