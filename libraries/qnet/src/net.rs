//! The Q-network: node encoder → two GATv2 layers → LSTM over the agent's history → dueling head.

use std::path::Path;

use swarmbridge_task::LocalGraph;
use swarmbridge_task::action::Action;
use tch::{Device, Kind, Tensor, nn};

use crate::ACTIONS;
use crate::config::{QNetConfig, RecurrentState};
use crate::error::QNetError;
use crate::gat::{GatLayer, StarPattern};
use crate::graph::GraphBatch;
use crate::init::{Dense, FLOAT_CPU, SeededInit, dim};
use crate::weights;

/// The shared Q-network, with its parameters in its own [`nn::VarStore`] on the CPU.
#[derive(Debug)]
pub struct QNet {
    config: QNetConfig,
    vs: nn::VarStore,
    encoder: [Dense; 2],
    layers: [GatLayer; 2],
    lstm: Lstm,
    value: [Dense; 2],
    advantage: [Dense; 2],
    pattern: StarPattern,
}

/// One LSTM layer's parameters, in libtorch's fused-kernel order and gate layout (i, f, g, o).
#[derive(Debug)]
struct Lstm {
    w_ih: Tensor,
    w_hh: Tensor,
    b_ih: Tensor,
    b_hh: Tensor,
}

impl QNet {
    /// A network initialised deterministically from `seed`: the same seed gives the same
    /// weights, on any thread, whatever else uses libtorch's random generator.
    ///
    /// # Panics
    /// If `config` is invalid ([`QNetConfig::validate`]); [`try_new`](Self::try_new) returns it
    /// as an error instead.
    pub fn new(config: QNetConfig, seed: i64) -> Self {
        match Self::try_new(config, seed) {
            Ok(net) => net,
            Err(e) => panic!("QNet::new: {e}"),
        }
    }

    /// [`new`](Self::new), refusing an invalid configuration.
    pub fn try_new(config: QNetConfig, seed: i64) -> Result<Self, QNetError> {
        config.validate()?;
        let vs = nn::VarStore::new(Device::Cpu);
        let root = vs.root();
        let mut init = SeededInit::new(seed);
        let init = &mut init;
        let (h, l) = (config.hidden, config.lstm_hidden);
        let encoder = root.sub("encoder");
        let encoder = [
            Dense::new(init, &encoder.sub("0"), config.node_features, h, true),
            Dense::new(init, &encoder.sub("1"), h, h, true),
        ];
        let gat = root.sub("gat");
        let layers =
            [0, 1].map(|i| GatLayer::new(init, &gat.sub(i), h, config.heads, config.edge_features));
        let path = root.sub("lstm");
        let bound = 1.0 / (l as f64).sqrt();
        let (h4, hi, li) = (dim(4 * l), dim(h), dim(l));
        let lstm = Lstm {
            w_ih: init.uniform_var(&path, "w_ih", &[h4, hi], bound),
            w_hh: init.uniform_var(&path, "w_hh", &[h4, li], bound),
            b_ih: init.uniform_var(&path, "b_ih", &[h4], bound),
            b_hh: init.uniform_var(&path, "b_hh", &[h4], bound),
        };
        let value = root.sub("value");
        let value = [
            Dense::new(init, &value.sub("0"), l, h, true),
            Dense::new(init, &value.sub("1"), h, 1, true),
        ];
        let advantage = root.sub("advantage");
        let advantage = [
            Dense::new(init, &advantage.sub("0"), l, h, true),
            Dense::new(init, &advantage.sub("1"), h, ACTIONS, true),
        ];
        let pattern = StarPattern::new(config.max_nodes, config.edge_features);
        Ok(Self {
            config,
            vs,
            encoder,
            layers,
            lstm,
            value,
            advantage,
            pattern,
        })
    }

    /// A network with this one's configuration and weights (not its gradients).
    pub fn try_clone(&self) -> Result<Self, QNetError> {
        let mut copy = Self::try_new(self.config.clone(), 0)?;
        copy.copy_from(self)?;
        Ok(copy)
    }

    /// Its sizes.
    pub fn config(&self) -> &QNetConfig {
        &self.config
    }

    /// Its parameters, for an optimiser.
    pub fn var_store(&self) -> &nn::VarStore {
        &self.vs
    }

    /// Its parameters, mutably (freezing, say).
    pub fn var_store_mut(&mut self) -> &mut nn::VarStore {
        &mut self.vs
    }

    /// Q-values `[B, T, ACTIONS]` over `B` sequences of `T` steps, each starting from `state`
    /// (`h`, `c`, each `[B, lstm_hidden]`; `None` = zeros, an episode's start), and the state
    /// after the last step, in the same shape.
    ///
    /// # Panics
    /// If the batch or the state does not fit this network; [`f_forward`](Self::f_forward)
    /// returns that as an error instead.
    pub fn forward(
        &self,
        graphs: &GraphBatch,
        state: Option<(&Tensor, &Tensor)>,
    ) -> (Tensor, (Tensor, Tensor)) {
        match self.f_forward(graphs, state) {
            Ok(out) => out,
            Err(e) => panic!("QNet::forward: {e}"),
        }
    }

    /// [`forward`](Self::forward), refusing a batch or state that does not fit.
    pub fn f_forward(
        &self,
        graphs: &GraphBatch,
        state: Option<(&Tensor, &Tensor)>,
    ) -> Result<(Tensor, (Tensor, Tensor)), QNetError> {
        graphs.check(&self.config)?;
        if graphs.batch == 0 || graphs.time == 0 {
            return Err(QNetError::shape(
                "batch (B, T)",
                "both positive",
                format!("({}, {})", graphs.batch, graphs.time),
            ));
        }
        if let Some((h, c)) = state {
            let want = vec![dim(graphs.batch), dim(self.config.lstm_hidden)];
            for (what, t) in [("LSTM h", h), ("LSTM c", c)] {
                if t.size() != want || t.f_kind()? != Kind::Float {
                    return Err(QNetError::shape(
                        what,
                        format!("f32 {want:?}"),
                        format!("{:?} {:?}", t.f_kind()?, t.size()),
                    ));
                }
            }
        }
        Ok(self.forward_unchecked(graphs, state))
    }

    fn forward_unchecked(
        &self,
        graphs: &GraphBatch,
        state: Option<(&Tensor, &Tensor)>,
    ) -> (Tensor, (Tensor, Tensor)) {
        let c = &self.config;
        let (b, t) = (dim(graphs.batch), dim(graphs.time));
        let (k, hidden, lstm) = (dim(c.max_nodes), dim(c.hidden), dim(c.lstm_hidden));
        let g = b * t;
        let mask = graphs.mask.reshape([g, k]);
        // `masked_fill`, not a product: NaN or infinite garbage in padding must not survive
        // (NaN · 0 is NaN). Everything downstream is finite, so later masks can multiply.
        let padding = mask.logical_not().unsqueeze(-1);
        let nodes = graphs
            .nodes
            .reshape([g, k, dim(c.node_features)])
            .masked_fill(&padding, 0.0);
        let edges = graphs
            .edges
            .reshape([g, k, dim(c.edge_features)])
            .masked_fill(&padding, 0.0);
        let star = self.pattern.graph(&mask, &edges);
        // Padding slots' encodings are those of zeros: no attention reaches them, and the
        // layers zero their own outputs there.
        let h = self.encoder[0].forward(&nodes).relu();
        let h = self.encoder[1].forward(&h).relu();
        let h = self.layers[0].forward(&h, &star);
        let own = self.layers[1]
            .forward_agent(&h, &star)
            .reshape([b, t, hidden]);
        let (h0, c0) = match state {
            Some((h, c)) => (h.unsqueeze(0), c.unsqueeze(0)),
            None => (
                Tensor::zeros([1, b, lstm], FLOAT_CPU),
                Tensor::zeros([1, b, lstm], FLOAT_CPU),
            ),
        };
        let p = &self.lstm;
        let (out, hn, cn) = own.lstm(
            &[&h0, &c0],
            &[&p.w_ih, &p.w_hh, &p.b_ih, &p.b_hh],
            true,
            1,
            0.0,
            false,
            false,
            true,
        );
        let value = self.value[1].forward(&self.value[0].forward(&out).relu());
        let advantage = self.advantage[1].forward(&self.advantage[0].forward(&out).relu());
        let q = value + &advantage - advantage.mean_dim(-1, true, Kind::Float);
        (q, (hn.squeeze_dim(0), cn.squeeze_dim(0)))
    }

    /// One decision step for many arenas at once (the agent process's inference), without
    /// gradients: reads and updates each arena's state in place and returns its Q-values.
    /// Exactly the computation [`forward`](Self::forward) does over a sequence, one step at a time.
    pub fn act(
        &self,
        graphs: &[&LocalGraph],
        states: &mut [RecurrentState],
    ) -> Result<Vec<[f32; ACTIONS]>, QNetError> {
        if graphs.len() != states.len() {
            return Err(QNetError::shape(
                "recurrent states",
                graphs.len(),
                states.len(),
            ));
        }
        if graphs.is_empty() {
            return Ok(Vec::new());
        }
        let l = self.config.lstm_hidden;
        for state in states.iter() {
            if state.h.len() != l || state.c.len() != l {
                return Err(QNetError::shape(
                    "recurrent state (h, c)",
                    format!("({l}, {l})"),
                    format!("({}, {})", state.h.len(), state.c.len()),
                ));
            }
        }
        let n = graphs.len();
        let batch = GraphBatch::from_graphs(&self.config, n, 1, graphs)?;
        let stack = |part: fn(&RecurrentState) -> &[f32]| {
            let flat: Vec<f32> = states
                .iter()
                .flat_map(|s| part(s).iter().copied())
                .collect();
            Tensor::from_slice(&flat).view([dim(n), dim(l)])
        };
        let h = stack(|s| &s.h);
        let c = stack(|s| &s.c);
        let (q, (h, c)) = tch::no_grad(|| self.forward_unchecked(&batch, Some((&h, &c))));
        let flat = |t: &Tensor| Vec::<f32>::try_from(t.contiguous().view(-1));
        let (q, h, c) = (flat(&q)?, flat(&h)?, flat(&c)?);
        for ((state, h), c) in states
            .iter_mut()
            .zip(h.chunks_exact(l))
            .zip(c.chunks_exact(l))
        {
            state.h.copy_from_slice(h);
            state.c.copy_from_slice(c);
        }
        Ok(q.chunks_exact(ACTIONS)
            .map(|row| std::array::from_fn(|a| row[a]))
            .collect())
    }

    /// The weights, in tch's VarStore stream format (a libtorch archive of named tensors).
    pub fn to_bytes(&self) -> Result<Vec<u8>, QNetError> {
        weights::to_bytes(&self.vs)
    }

    /// Replaces the weights with [`to_bytes`](Self::to_bytes) output. All or nothing: bytes that
    /// do not parse, or hold a tensor too many, too few, or of another name, shape or kind,
    /// leave this network unchanged and are an error.
    pub fn load_bytes(&mut self, bytes: &[u8]) -> Result<(), QNetError> {
        weights::load_bytes(&self.vs, bytes)
    }

    /// Writes [`to_bytes`](Self::to_bytes) to a file.
    pub fn save(&self, path: &Path) -> Result<(), QNetError> {
        std::fs::write(path, self.to_bytes()?)?;
        Ok(())
    }

    /// Loads a file written by [`save`](Self::save), as [`load_bytes`](Self::load_bytes) does.
    pub fn load(&mut self, path: &Path) -> Result<(), QNetError> {
        let bytes = std::fs::read(path)?;
        self.load_bytes(&bytes)
    }

    /// Copies another network's weights into this one (the target network's sync).
    pub fn copy_from(&mut self, other: &QNet) -> Result<(), QNetError> {
        if self.config != other.config {
            return Err(QNetError::Weights(format!(
                "configuration {:?} differs from {:?}",
                other.config, self.config
            )));
        }
        self.vs.copy(&other.vs)?;
        Ok(())
    }
}

/// The greedy action of one decision's Q-values (ties: the lowest index).
pub fn greedy(q: &[f32; ACTIONS]) -> Action {
    let best = q
        .iter()
        .enumerate()
        .fold((0, f32::NEG_INFINITY), |(bi, bq), (i, &v)| {
            if v > bq { (i, v) } else { (bi, bq) }
        })
        .0;
    Action::from_index(best).unwrap_or(Action::STAY)
}
