//! The learner's optimisation loop: online net, target net, Adam ([`Adam`], whose moments a
//! checkpoint keeps), and for QMIX the mixer and its target.

use tch::{Tensor, nn};

use crate::adam::Adam;
use crate::config::QNetConfig;
use crate::error::QNetError;
use crate::loss::{DqnParams, SequenceBatch, double_dqn_loss, qmix_loss};
use crate::mixer::Mixer;
use crate::net::QNet;

/// Gradients are rescaled to at most this global L2 norm before each step, as R2D2 and most
/// recurrent DQNs do: early TD errors through the LSTM can be large.
pub const GRAD_CLIP_NORM: f64 = 10.0;

/// What one gradient step measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainStats {
    /// Mean Huber loss.
    pub loss: f64,
    /// Mean |TD error|.
    pub td_abs: f64,
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
}

/// Online net + target net + Adam: what the learner process drives.
pub struct Trainer {
    online: QNet,
    target: QNet,
    optimizer: Adam,
    mixing: Option<Mixing>,
    steps: u64,
}

/// QMIX's mixer, its target and their own Adam (a `VarStore` is one optimiser's).
struct Mixing {
    online: Mixer,
    target: Mixer,
    optimizer: Adam,
}

impl std::fmt::Debug for Trainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trainer")
            .field("config", self.online.config())
            .field("mixer", &self.mixer().map(|(m, _)| m.config()))
            .field("steps", &self.steps)
            .finish_non_exhaustive()
    }
}

impl Trainer {
    /// A fresh online net from `seed`, a target net equal to it, and Adam at learning rate `lr`.
    ///
    /// # Panics
    /// If `config` is invalid ([`QNetConfig::validate`]) or libtorch cannot create the
    /// optimiser; [`try_new`](Self::try_new) returns those as errors instead.
    pub fn new(config: QNetConfig, seed: i64, lr: f64) -> Self {
        match Self::try_new(config, seed, lr) {
            Ok(trainer) => trainer,
            Err(e) => panic!("Trainer::new: {e}"),
        }
    }

    /// [`new`](Self::new), returning failures.
    pub fn try_new(config: QNetConfig, seed: i64, lr: f64) -> Result<Self, QNetError> {
        let online = QNet::try_new(config, seed)?;
        let target = online.try_clone()?;
        Self::try_from_nets(online, target, lr)
    }

    /// Resumes training from existing networks (a checkpoint's), with a fresh Adam at `lr`.
    ///
    /// # Panics
    /// If the two networks' configurations differ or libtorch cannot create the optimiser;
    /// [`try_from_nets`](Self::try_from_nets) returns those as errors instead.
    pub fn from_nets(online: QNet, target: QNet, lr: f64) -> Self {
        match Self::try_from_nets(online, target, lr) {
            Ok(trainer) => trainer,
            Err(e) => panic!("Trainer::from_nets: {e}"),
        }
    }

    /// [`from_nets`](Self::from_nets), returning failures.
    pub fn try_from_nets(online: QNet, target: QNet, lr: f64) -> Result<Self, QNetError> {
        if online.config() != target.config() {
            return Err(QNetError::Weights(format!(
                "target configuration {:?} differs from the online {:?}",
                target.config(),
                online.config()
            )));
        }
        let optimizer = Adam::new(online.var_store(), lr)?;
        Ok(Self {
            online,
            target,
            optimizer,
            mixing: None,
            steps: 0,
        })
    }

    /// Trains with QMIX's `mixer` (and `target` its target copy), with its own Adam at `lr`:
    /// [`train_step`](Self::train_step) then takes [`qmix_loss`].
    pub fn with_mixer(mut self, mixer: Mixer, target: Mixer, lr: f64) -> Result<Self, QNetError> {
        if mixer.config() != target.config() {
            return Err(QNetError::Weights(format!(
                "target mixer {:?} differs from the online {:?}",
                target.config(),
                mixer.config()
            )));
        }
        let optimizer = Adam::new(mixer.var_store(), lr)?;
        self.mixing = Some(Mixing {
            online: mixer,
            target,
            optimizer,
        });
        Ok(self)
    }

    /// The mixer and its target, if training with QMIX.
    pub fn mixer(&self) -> Option<(&Mixer, &Mixer)> {
        self.mixing.as_ref().map(|m| (&m.online, &m.target))
    }

    /// The network being trained (whose weights go to the agents).
    pub fn online(&self) -> &QNet {
        &self.online
    }

    /// The target network.
    pub fn target(&self) -> &QNet {
        &self.target
    }

    /// Gradient steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Changes the learning rate (for a schedule).
    pub fn set_lr(&mut self, lr: f64) {
        self.optimizer.set_lr(lr);
        if let Some(m) = &mut self.mixing {
            m.optimizer.set_lr(lr);
        }
    }

    /// Adam's moments: the network's, and the mixer's if training with QMIX
    /// ([`Adam::to_bytes`]).
    pub fn optimizer_bytes(&self) -> Result<(Vec<u8>, Option<Vec<u8>>), QNetError> {
        Ok((
            self.optimizer.to_bytes()?,
            self.mixing
                .as_ref()
                .map(|m| m.optimizer.to_bytes())
                .transpose()?,
        ))
    }

    /// Restores [`optimizer_bytes`](Self::optimizer_bytes) output (a checkpoint's), all or
    /// nothing; a mixer's state is required exactly when training with one.
    pub fn load_optimizer(&mut self, net: &[u8], mixer: Option<&[u8]>) -> Result<(), QNetError> {
        match (&mut self.mixing, mixer) {
            (Some(m), Some(bytes)) => {
                let before = m.optimizer.to_bytes()?;
                m.optimizer.load_bytes(bytes)?;
                if let Err(e) = self.optimizer.load_bytes(net) {
                    m.optimizer.load_bytes(&before)?;
                    return Err(e);
                }
                Ok(())
            }
            (None, None) => self.optimizer.load_bytes(net),
            (Some(_), None) => Err(QNetError::Checkpoint(
                "the mixer's optimiser state is missing".into(),
            )),
            (None, Some(_)) => Err(QNetError::Checkpoint(
                "an optimiser state for a mixer this training does not have".into(),
            )),
        }
    }

    /// Loads weights (a checkpoint's) into both nets. Adam's moments are kept.
    pub fn load_bytes(&mut self, bytes: &[u8]) -> Result<(), QNetError> {
        self.online.load_bytes(bytes)?;
        self.sync_target()
    }

    /// One Adam step on [`double_dqn_loss`] (or [`qmix_loss`] with a mixer), with the gradient's
    /// global norm, over the network and the mixer, clipped to [`GRAD_CLIP_NORM`].
    pub fn train_step(
        &mut self,
        batch: &SequenceBatch,
        params: &DqnParams,
    ) -> Result<TrainStats, QNetError> {
        let (loss, td_abs) = match &self.mixing {
            None => double_dqn_loss(&self.online, &self.target, batch, params)?,
            Some(m) => qmix_loss(
                &self.online,
                &self.target,
                (&m.online, &m.target),
                batch,
                params,
            )?,
        };
        self.optimizer.zero_grad();
        if let Some(m) = &mut self.mixing {
            m.optimizer.zero_grad();
        }
        loss.f_backward()?;
        let mut stores = vec![self.online.var_store()];
        stores.extend(self.mixing.as_ref().map(|m| m.online.var_store()));
        let grad_norm = tch::no_grad(|| clip_grad_norm(&stores, GRAD_CLIP_NORM))?;
        self.optimizer.step()?;
        if let Some(m) = &mut self.mixing {
            m.optimizer.step()?;
        }
        self.steps += 1;
        Ok(TrainStats {
            loss: f64::try_from(&loss)?,
            td_abs,
            grad_norm,
        })
    }

    /// Copies the online weights into the target net (and the mixer's into its target).
    pub fn sync_target(&mut self) -> Result<(), QNetError> {
        if let Some(m) = &mut self.mixing {
            m.target.copy_from(&m.online)?;
        }
        self.target.copy_from(&self.online)
    }
}

/// Rescales the gradients of every store's variables to at most `max` global L2 norm together;
/// returns the norm before.
fn clip_grad_norm(stores: &[&nn::VarStore], max: f64) -> Result<f64, QNetError> {
    let grads: Vec<Tensor> = stores
        .iter()
        .flat_map(|vs| vs.trainable_variables())
        .map(|v| v.grad())
        .filter(Tensor::defined)
        .collect();
    if grads.is_empty() {
        return Ok(0.0);
    }
    let norms: Vec<Tensor> = grads.iter().map(Tensor::norm).collect();
    let norm = f64::try_from(Tensor::stack(&norms, 0).norm())?;
    if norm > max {
        let scale = max / (norm + 1e-6);
        for mut grad in grads {
            let _ = grad.f_mul_scalar_(scale)?;
        }
    }
    Ok(norm)
}
