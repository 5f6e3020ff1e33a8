//! Stacking padded observations into batch tensors.

use swarmbridge_task::LocalGraph;
use tch::Tensor;

use crate::config::QNetConfig;
use crate::error::QNetError;
use crate::init::dim;

/// Padded, masked graphs stacked as `[B, T, K, F]` tensors (`K = max_nodes`): `B` sequences of `T`
/// steps each, in b-major order (graph `b * T + t` is step `t` of sequence `b`).
///
/// The agent process batches one step of many arenas (`T = 1`); the learner batches replayed
/// sequences, which it keeps as flat arrays, hence [`from_slices`](Self::from_slices).
#[derive(Debug)]
pub struct GraphBatch {
    /// Node features, `[B, T, K, node_features]` f32.
    pub nodes: Tensor,
    /// Edge features from node 0 to each slot, `[B, T, K, edge_features]` f32.
    pub edges: Tensor,
    /// Which slots hold a node, `[B, T, K]` bool.
    pub mask: Tensor,
    /// Sequences, `B`.
    pub batch: usize,
    /// Steps per sequence, `T`.
    pub time: usize,
}

impl GraphBatch {
    /// Stacks `batch * time` observations, `graphs[b * time + t]`.
    pub fn from_graphs(
        config: &QNetConfig,
        batch: usize,
        time: usize,
        graphs: &[&LocalGraph],
    ) -> Result<Self, QNetError> {
        let count = batch * time;
        if graphs.len() != count {
            return Err(QNetError::shape(
                "graphs",
                format!("{batch}×{time}"),
                graphs.len(),
            ));
        }
        for graph in graphs {
            check_layout(config, graph)?;
        }
        let mut nodes = Vec::with_capacity(count * config.max_nodes * config.node_features);
        let mut edges = Vec::with_capacity(count * config.max_nodes * config.edge_features);
        let mut mask = Vec::with_capacity(count * config.max_nodes);
        for graph in graphs {
            nodes.extend_from_slice(graph.nodes());
            edges.extend_from_slice(graph.edges());
            mask.extend_from_slice(graph.mask());
        }
        Self::from_slices(config, batch, time, &nodes, &edges, &mask)
    }

    /// Stacks row-major flat arrays laid out as [`LocalGraph`]s one after another, b-major.
    pub fn from_slices(
        config: &QNetConfig,
        batch: usize,
        time: usize,
        nodes: &[f32],
        edges: &[f32],
        mask: &[bool],
    ) -> Result<Self, QNetError> {
        let slots = batch * time * config.max_nodes;
        for (what, len, per_slot) in [
            ("node features", nodes.len(), config.node_features),
            ("edge features", edges.len(), config.edge_features),
            ("mask", mask.len(), 1),
        ] {
            if len != slots * per_slot {
                return Err(QNetError::shape(what, slots * per_slot, len));
            }
        }
        let (b, t, k) = (dim(batch), dim(time), dim(config.max_nodes));
        Ok(Self {
            nodes: Tensor::from_slice(nodes).view([b, t, k, dim(config.node_features)]),
            edges: Tensor::from_slice(edges).view([b, t, k, dim(config.edge_features)]),
            mask: Tensor::from_slice(mask).view([b, t, k]),
            batch,
            time,
        })
    }

    /// Steps `start..start + len` of every sequence (views, no copy): the loss runs burn-in and
    /// training steps separately.
    pub fn narrow_time(&self, start: usize, len: usize) -> Result<Self, QNetError> {
        if start + len > self.time {
            return Err(QNetError::shape(
                "time window",
                format!("within 0..{}", self.time),
                format!("{start}..{}", start + len),
            ));
        }
        let (s, l) = (dim(start), dim(len));
        Ok(Self {
            nodes: self.nodes.narrow(1, s, l),
            edges: self.edges.narrow(1, s, l),
            mask: self.mask.narrow(1, s, l),
            batch: self.batch,
            time: len,
        })
    }

    /// Checks that the tensors have the shapes and kinds `config` and the declared `B`, `T` need;
    /// the fields are public, so a batch built by hand may not.
    pub fn check(&self, config: &QNetConfig) -> Result<(), QNetError> {
        let (b, t, k) = (dim(self.batch), dim(self.time), dim(config.max_nodes));
        for (what, tensor, want, kind) in [
            (
                "node tensor",
                &self.nodes,
                vec![b, t, k, dim(config.node_features)],
                tch::Kind::Float,
            ),
            (
                "edge tensor",
                &self.edges,
                vec![b, t, k, dim(config.edge_features)],
                tch::Kind::Float,
            ),
            ("mask tensor", &self.mask, vec![b, t, k], tch::Kind::Bool),
        ] {
            let size = tensor.size();
            if size != want {
                return Err(QNetError::shape(
                    what,
                    format!("{want:?}"),
                    format!("{size:?}"),
                ));
            }
            let got = tensor.f_kind()?;
            if got != kind {
                return Err(QNetError::shape(
                    what,
                    format!("{kind:?}"),
                    format!("{got:?}"),
                ));
            }
        }
        Ok(())
    }
}

/// Checks that an observation has the layout the network was built for.
pub(crate) fn check_layout(config: &QNetConfig, graph: &LocalGraph) -> Result<(), QNetError> {
    let want = (config.max_nodes, config.node_features, config.edge_features);
    let got = (
        graph.max_nodes(),
        graph.node_features(),
        graph.edge_features(),
    );
    if want == got {
        Ok(())
    } else {
        Err(QNetError::shape(
            "observation layout (slots, node features, edge features)",
            format!("{want:?}"),
            format!("{got:?}"),
        ))
    }
}
