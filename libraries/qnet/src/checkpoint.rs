//! The checkpoint directory: what the learner saves and what `swarmbridge eval` and `--resume`
//! read back.
//!
//! ```text
//! <dir>/online.ot    the online network's weights (tch VarStore format)
//! <dir>/target.ot    the target network's weights
//! <dir>/state.json   CheckpointState: the network's sizes and the training counters
//! <dir>/mixer.ot          QMIX only: the mixer's weights (the agents never read it)
//! <dir>/mixer-target.ot   QMIX only: the target mixer's
//! <dir>/adam.ot           Adam's moments for the network (absent in checkpoints from before them)
//! <dir>/mixer-adam.ot     QMIX only: Adam's moments for the mixer
//! ```
//!
//! A checkpoint is written next to the old one (`<dir>.new`) and swapped in by renames, so a
//! process killed mid-save leaves the previous checkpoint whole: [`resolve`] falls back to
//! `<dir>.old` for the instant between the two renames.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::{Mixer, MixerConfig, QNet, QNetConfig, QNetError, Trainer};

/// The online network's file.
pub const ONLINE: &str = "online.ot";
/// The target network's file.
pub const TARGET: &str = "target.ot";
/// The counters' file.
pub const STATE: &str = "state.json";
/// The mixer's file (QMIX).
pub const MIXER: &str = "mixer.ot";
/// The target mixer's file (QMIX).
pub const MIXER_TARGET: &str = "mixer-target.ot";
/// Adam's moments for the network.
pub const ADAM: &str = "adam.ot";
/// Adam's moments for the mixer (QMIX).
pub const MIXER_ADAM: &str = "mixer-adam.ot";
/// Version of this layout.
pub const FORMAT: u32 = 1;

/// Training counters and the network's sizes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointState {
    /// [`FORMAT`] of the writer.
    pub format: u32,
    /// The experiment's name.
    pub experiment: String,
    /// The network's sizes (a checkpoint only loads into a network of these).
    pub qnet: QNetConfig,
    /// Gradient steps taken.
    pub gradient_steps: u64,
    /// Environment steps behind them.
    pub env_steps: u64,
    /// Weights version last pushed to the agents.
    pub weights_version: u64,
    /// Episodes reported by the world.
    pub episodes: u64,
    /// Transitions received from the agents.
    pub transitions_received: u64,
    /// Wall-clock seconds of training so far (over every resumed session).
    pub wall_clock_s: f64,
    /// The mixer's sizes, if the run trains with QMIX (absent in every other checkpoint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mixer: Option<MixerConfig>,
    /// Sessions of the training so far, this one included (1 in checkpoints from before the
    /// field: they had one at least). A resumed session's episodes start past the earlier ones'.
    #[serde(default = "one_session")]
    pub sessions: u64,
}

fn one_session() -> u64 {
    1
}

fn io(path: &Path, e: &std::io::Error) -> QNetError {
    QNetError::Checkpoint(format!("{}: {e}", path.display()))
}

/// The directory to read: `dir`, or `<dir>.old` if a save was interrupted between its renames.
pub fn resolve(dir: &Path) -> PathBuf {
    if dir.join(STATE).exists() {
        return dir.to_path_buf();
    }
    let old = sibling(dir, "old");
    if old.join(STATE).exists() {
        old
    } else {
        dir.to_path_buf()
    }
}

fn sibling(dir: &Path, suffix: &str) -> PathBuf {
    let mut name = dir
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(format!(".{suffix}"));
    dir.with_file_name(name)
}

/// Saves the trainer's networks (and mixers) and the counters into `dir`, replacing what was
/// there atomically. `state.mixer` is written as the trainer's.
pub fn save(dir: &Path, trainer: &Trainer, state: &CheckpointState) -> Result<(), QNetError> {
    let new = sibling(dir, "new");
    let old = sibling(dir, "old");
    if new.exists() {
        std::fs::remove_dir_all(&new).map_err(|e| io(&new, &e))?;
    }
    std::fs::create_dir_all(&new).map_err(|e| io(&new, &e))?;
    trainer.online().save(&new.join(ONLINE))?;
    trainer.target().save(&new.join(TARGET))?;
    if let Some((mixer, target)) = trainer.mixer() {
        std::fs::write(new.join(MIXER), mixer.to_bytes()?).map_err(|e| io(&new, &e))?;
        std::fs::write(new.join(MIXER_TARGET), target.to_bytes()?).map_err(|e| io(&new, &e))?;
    }
    let (adam, mixer_adam) = trainer.optimizer_bytes()?;
    std::fs::write(new.join(ADAM), adam).map_err(|e| io(&new, &e))?;
    if let Some(bytes) = mixer_adam {
        std::fs::write(new.join(MIXER_ADAM), bytes).map_err(|e| io(&new, &e))?;
    }
    let state = CheckpointState {
        mixer: trainer.mixer().map(|(m, _)| m.config().clone()),
        ..state.clone()
    };
    let text = serde_json::to_string_pretty(&state)
        .map_err(|e| QNetError::Checkpoint(format!("encoding the state: {e}")))?;
    std::fs::write(new.join(STATE), text).map_err(|e| io(&new, &e))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| io(&old, &e))?;
    }
    if dir.exists() {
        std::fs::rename(dir, &old).map_err(|e| io(dir, &e))?;
    }
    std::fs::rename(&new, dir).map_err(|e| io(dir, &e))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| io(&old, &e))?;
    }
    Ok(())
}

/// Reads the counters of the checkpoint in `dir`.
pub fn load_state(dir: &Path) -> Result<CheckpointState, QNetError> {
    let path = resolve(dir).join(STATE);
    let text = std::fs::read_to_string(&path).map_err(|e| io(&path, &e))?;
    let state: CheckpointState = serde_json::from_str(&text)
        .map_err(|e| QNetError::Checkpoint(format!("{}: {e}", path.display())))?;
    if state.format != FORMAT {
        return Err(QNetError::Checkpoint(format!(
            "{}: checkpoint format {}, this build reads {FORMAT}",
            path.display(),
            state.format
        )));
    }
    Ok(state)
}

/// The online network of the checkpoint in `dir`, for a network of `config`.
pub fn load_online(dir: &Path, config: &QNetConfig) -> Result<QNet, QNetError> {
    load_net(dir, ONLINE, config)
}

/// The target network of the checkpoint in `dir`.
pub fn load_target(dir: &Path, config: &QNetConfig) -> Result<QNet, QNetError> {
    load_net(dir, TARGET, config)
}

fn load_net(dir: &Path, file: &str, config: &QNetConfig) -> Result<QNet, QNetError> {
    let dir = resolve(dir);
    let state = load_state(&dir)?;
    if let Some(why) = state.qnet.cannot_serve(config) {
        return Err(QNetError::Checkpoint(format!(
            "{}: its network has {why} by this experiment",
            dir.display()
        )));
    }
    // The experiment's padding, the checkpoint's weights.
    let mut net = QNet::new(config.clone(), 0);
    net.load(&dir.join(file))?;
    Ok(net)
}

/// Restores Adam's moments of the checkpoint in `dir` into `trainer`: `Ok(false)` if the
/// checkpoint has none (written before they were kept; the moments then start afresh).
pub fn load_optimizer(dir: &Path, trainer: &mut Trainer) -> Result<bool, QNetError> {
    let dir = resolve(dir);
    let path = dir.join(ADAM);
    if !path.exists() {
        return Ok(false);
    }
    let net = std::fs::read(&path).map_err(|e| io(&path, &e))?;
    let mixer_path = dir.join(MIXER_ADAM);
    let mixer = if mixer_path.exists() {
        Some(std::fs::read(&mixer_path).map_err(|e| io(&mixer_path, &e))?)
    } else {
        None
    };
    trainer.load_optimizer(&net, mixer.as_deref())?;
    Ok(true)
}

/// The mixer and target mixer of the checkpoint in `dir`: `None` if it was not trained with QMIX.
pub fn load_mixers(dir: &Path) -> Result<Option<(Mixer, Mixer)>, QNetError> {
    let dir = resolve(dir);
    let Some(config) = load_state(&dir)?.mixer else {
        return Ok(None);
    };
    let read = |file: &str| -> Result<Mixer, QNetError> {
        let path = dir.join(file);
        let bytes = std::fs::read(&path).map_err(|e| io(&path, &e))?;
        let mut mixer = Mixer::try_new(config.clone(), 0)?;
        mixer.load_bytes(&bytes)?;
        Ok(mixer)
    };
    Ok(Some((read(MIXER)?, read(MIXER_TARGET)?)))
}
