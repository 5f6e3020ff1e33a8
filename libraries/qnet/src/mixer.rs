//! QMIX's monotonic mixing network (Rashid et al., "QMIX: Monotonic Value Function Factorisation
//! for Deep Multi-Agent Reinforcement Learning", 2018): the learner's alone.
//!
//! The team's value `Q_tot = f(Q_1 … Q_N; s)` is a two-layer network of the agents' values whose
//! weights are produced from the joint state `s` by hypernetworks and made non-negative, so
//! `∂Q_tot/∂Q_i ≥ 0`: each agent's greedy action is also the team's greedy joint action, and the
//! agents still act each on its own `Q_i`. VDN is the special case `f = mean`; the state-dependent
//! weights let a bridge be credited more to the agent whose move completed it.

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor, nn};

use crate::error::QNetError;
use crate::graph::GraphBatch;
use crate::init::{Dense, SeededInit, dim};
use crate::weights;

/// The mixer's sizes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MixerConfig {
    /// Agents mixed, `N`.
    pub agents: usize,
    /// Features of the joint state (see [`joint_state`]): `N ×` the network's node features.
    pub state_features: usize,
    /// Width of the mixing layer.
    pub embed: usize,
}

/// The mixing network and its hypernetworks, with its parameters in its own [`nn::VarStore`].
#[derive(Debug)]
pub struct Mixer {
    config: MixerConfig,
    vs: nn::VarStore,
    /// `s ↦ W1`, `[N × embed]` once made non-negative.
    w1: Dense,
    /// `s ↦ b1`, `[embed]`.
    b1: Dense,
    /// `s ↦ w2`, `[embed]` once made non-negative.
    w2: Dense,
    /// `s ↦ b2`, a scalar through one hidden layer (the state's value, unconstrained).
    b2: [Dense; 2],
}

impl Mixer {
    /// A mixer initialised deterministically from `seed`.
    pub fn try_new(config: MixerConfig, seed: i64) -> Result<Self, QNetError> {
        if config.agents == 0 || config.state_features == 0 || config.embed == 0 {
            return Err(QNetError::Invalid(format!(
                "a mixer needs agents, state features and a width: {config:?}"
            )));
        }
        let vs = nn::VarStore::new(Device::Cpu);
        let root = vs.root();
        let mut init = SeededInit::new(seed);
        let init = &mut init;
        let (s, e) = (config.state_features, config.embed);
        let w1 = Dense::new(init, &root.sub("w1"), s, config.agents * e, true);
        let b1 = Dense::new(init, &root.sub("b1"), s, e, true);
        let w2 = Dense::new(init, &root.sub("w2"), s, e, true);
        let b2 = root.sub("b2");
        let b2 = [
            Dense::new(init, &b2.sub("0"), s, e, true),
            Dense::new(init, &b2.sub("1"), e, 1, true),
        ];
        Ok(Self {
            config,
            vs,
            w1,
            b1,
            w2,
            b2,
        })
    }

    /// A mixer with this one's configuration and weights (the target mixer).
    pub fn try_clone(&self) -> Result<Self, QNetError> {
        let mut copy = Self::try_new(self.config.clone(), 0)?;
        copy.copy_from(self)?;
        Ok(copy)
    }

    /// Its sizes.
    pub fn config(&self) -> &MixerConfig {
        &self.config
    }

    /// Its parameters, for an optimiser.
    pub fn var_store(&self) -> &nn::VarStore {
        &self.vs
    }

    /// `Q_tot`, `[G, T]`, of the agents' values `q` `[G, T, N]` in the joint states `state`
    /// `[G, T, state_features]`.
    pub fn f_forward(&self, q: &Tensor, state: &Tensor) -> Result<Tensor, QNetError> {
        let (n, e, s) = (
            dim(self.config.agents),
            dim(self.config.embed),
            dim(self.config.state_features),
        );
        let (qs, ss) = (q.size(), state.size());
        if qs.len() != 3 || qs[2] != n || ss.len() != 3 || ss[2] != s || qs[..2] != ss[..2] {
            return Err(QNetError::shape(
                "mixer inputs",
                format!("[G, T, {n}] and [G, T, {s}]"),
                format!("{qs:?} and {ss:?}"),
            ));
        }
        let (g, t) = (qs[0], qs[1]);
        let w1 = self.w1.forward(state).abs().view([g, t, n, e]);
        let hidden = (q.unsqueeze(-2).matmul(&w1).squeeze_dim(-2) + self.b1.forward(state)).elu();
        let w2 = self.w2.forward(state).abs();
        let b2 = self.b2[1]
            .forward(&self.b2[0].forward(state).relu())
            .squeeze_dim(-1);
        Ok((hidden * w2).sum_dim_intlist(-1, false, Kind::Float) + b2)
    }

    /// The weights, in tch's VarStore stream format.
    pub fn to_bytes(&self) -> Result<Vec<u8>, QNetError> {
        weights::to_bytes(&self.vs)
    }

    /// Replaces the weights with [`to_bytes`](Self::to_bytes) output, all or nothing.
    pub fn load_bytes(&mut self, bytes: &[u8]) -> Result<(), QNetError> {
        weights::load_bytes(&self.vs, bytes)
    }

    /// Copies another mixer's weights into this one (the target mixer's sync).
    pub fn copy_from(&mut self, other: &Mixer) -> Result<(), QNetError> {
        if self.config != other.config {
            return Err(QNetError::Weights(format!(
                "mixer configuration {:?} differs from {:?}",
                other.config, self.config
            )));
        }
        self.vs.copy(&other.vs)?;
        Ok(())
    }
}

/// The joint state the mixer reads, `[B / group, T, group × node_features]`, from a batch whose
/// consecutive `group` windows are one arena's agents over the same steps: each agent's own node
/// (slot 0 of its observation: its id, position, last action and the targets' positions), side
/// by side. Every agent sees the targets, so this is the whole arena but the UAVs' velocities.
pub fn joint_state(graphs: &GraphBatch, group: usize) -> Result<Tensor, QNetError> {
    if group == 0 || !graphs.batch.is_multiple_of(group) {
        return Err(QNetError::Invalid(format!(
            "a batch of {} windows is not in groups of {group}",
            graphs.batch
        )));
    }
    let own = graphs.nodes.select(2, 0);
    let features = own.size()[2];
    let (g, t) = (dim(graphs.batch / group), dim(graphs.time));
    Ok(own
        .view([g, dim(group), t, features])
        .permute([0, 2, 1, 3])
        .reshape([g, t, dim(group) * features]))
}
