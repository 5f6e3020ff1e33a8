//! GATv2-style attention with edge features over an agent's one-hop star, for a whole batch of
//! graphs at once.
//!
//! The observation holds one edge per slot, from the agent (node 0) to that slot. The attention
//! graph is the star around node 0 plus a self-loop on every slot: `j` attends to `k` iff
//! `mask_j && mask_k && (j == 0 || k == 0)`, or `j == k` (always, so that every softmax row is
//! finite, padding rows included; their output is zeroed afterwards by the mask). Pair `(0, k)`
//! carries edge `k` as observed, pair `(j, 0)` edge `j` with its offset reversed, a self-loop
//! `j > 0` no edge.
//!
//! Scores, per head: `e_jk = aᵀ LeakyReLU(W_l h_j + W_r h_k + W_e x_jk)`, softmax over `k`,
//! `out_j = Σ_k α_jk W_r h_k`.
//!
//! Of the `K²` pairs only `3K − 2` can ever be adjacent: row 0 (node 0 over all `K` slots) and,
//! for each `j > 0`, its self-loop and its edge to node 0. The layer computes exactly those, as
//! three batched `[G, ·, heads, d]` families, instead of a dense `[G, K, K, heads, d]` product
//! that would be mostly masked: half the work at `K = 5`, and linear rather than quadratic in the
//! number of agents. The last layer goes further and computes node 0's row alone
//! ([`GatLayer::forward_agent`]), the only one the LSTM reads. The dense formulation survives as
//! the test reference (`gat/dense.rs`), which both must match.

#[cfg(test)]
mod dense;

use tch::{Kind, Tensor, nn};

use crate::init::{Dense, FLOAT_CPU, SeededInit, dim};

/// Offsets of the edge features that change sign with the edge's direction (`Δp`).
const DIRECTED_FEATURES: usize = 2;
/// GATv2's LeakyReLU slope.
const NEGATIVE_SLOPE: f32 = 0.2;

/// Constants of the star for one network, built once.
#[derive(Debug)]
pub(crate) struct StarPattern {
    /// `[F_e]` f32: −1 on the directed features, 1 elsewhere.
    reverse: Tensor,
    /// `[1, K]` bool: true at slot 0, node 0's self-loop on row 0.
    self_slot: Tensor,
    /// `[1]` f32: the LeakyReLU slope, as the weight of `prelu` (one kernel instead of three).
    slope: Tensor,
}

impl StarPattern {
    pub(crate) fn new(max_nodes: usize, edge_features: usize) -> Self {
        let reverse: Vec<f32> = (0..edge_features)
            .map(|f| if f < DIRECTED_FEATURES { -1.0 } else { 1.0 })
            .collect();
        let self_slot: Vec<bool> = (0..max_nodes).map(|k| k == 0).collect();
        Self {
            reverse: Tensor::from_slice(&reverse),
            self_slot: Tensor::from_slice(&self_slot).view([1, dim(max_nodes)]),
            slope: Tensor::from_slice(&[NEGATIVE_SLOPE]),
        }
    }

    /// The attention graph of a batch: `mask` `[G, K]` bool (of real slots), `edges`
    /// `[G, K, F_e]` (already zero on padding).
    pub(crate) fn graph(&self, mask: &Tensor, edges: &Tensor) -> StarGraph {
        let k = mask.size()[1];
        // Pair (0, k) and pair (k, 0) need both ends real.
        let linked = mask.logical_and(&mask.narrow(1, 0, 1));
        let spoke_blocked = linked
            .logical_or(&self.self_slot)
            .logical_not()
            .unsqueeze(-1);
        let keep = mask.to_kind(Kind::Float).unsqueeze(-1);
        StarGraph {
            agent_keep: keep.narrow(1, 0, 1).squeeze_dim(1),
            keep,
            spoke_bias: Tensor::zeros(spoke_blocked.size(), FLOAT_CPU)
                .masked_fill(&spoke_blocked, f64::NEG_INFINITY),
            hub_open: linked
                .narrow(1, 1, k - 1)
                .to_kind(Kind::Float)
                .unsqueeze(-1),
            outgoing: edges.shallow_clone(),
            incoming: edges.narrow(1, 1, k - 1) * &self.reverse,
            slope: self.slope.shallow_clone(),
        }
    }
}

/// One batch's attention graph, shared by both layers.
#[derive(Debug)]
pub(crate) struct StarGraph {
    /// `[G, K, 1]` f32: 1 on real slots, 0 on padding. Everything it multiplies is finite (the
    /// inputs are sanitised on entry), so a product zeroes padding, six times faster than
    /// `masked_fill`.
    keep: Tensor,
    /// `[G, 1]` f32: `keep` of node 0.
    agent_keep: Tensor,
    /// `[G, K, 1]` f32: 0 where row 0's pair `(0, k)` is adjacent, −∞ where it is not.
    spoke_bias: Tensor,
    /// `[G, K − 1, 1]` f32: 1 where pair `(j, 0)`, `j ≥ 1`, is adjacent.
    hub_open: Tensor,
    /// `[G, K, F_e]`: the edge of pair `(0, k)` (edge 0, node 0's self-loop, for `k = 0`).
    outgoing: Tensor,
    /// `[G, K − 1, F_e]`: the edge of pair `(j, 0)`, `j ≥ 1`.
    incoming: Tensor,
    slope: Tensor,
}

/// One GATv2 layer with edge features, `heads` heads of `hidden / heads` dims, concatenated,
/// then a residual connection and ELU.
#[derive(Debug)]
pub(crate) struct GatLayer {
    w_l: Dense,
    w_r: Dense,
    w_e: Dense,
    attention: Tensor,
    bias: Tensor,
    heads: i64,
    head_dim: i64,
}

impl GatLayer {
    pub(crate) fn new(
        init: &mut SeededInit,
        path: &nn::Path<'_>,
        hidden: usize,
        heads: usize,
        edge_features: usize,
    ) -> Self {
        let head_dim = hidden / heads;
        // Glorot-uniform, as GATv2's reference implementation initialises the attention vector.
        let bound = (6.0 / (head_dim as f64 + 1.0)).sqrt();
        Self {
            w_l: Dense::new(init, &(path / "w_l"), hidden, hidden, true),
            w_r: Dense::new(init, &(path / "w_r"), hidden, hidden, true),
            w_e: Dense::new(init, &(path / "w_e"), edge_features, hidden, false),
            attention: init.uniform_var(path, "attention", &[dim(heads), dim(head_dim)], bound),
            bias: path.var_copy("bias", &Tensor::zeros([dim(hidden)], FLOAT_CPU)),
            heads: dim(heads),
            head_dim: dim(head_dim),
        }
    }

    /// `aᵀ LeakyReLU(x)` per head: `[…, heads, d]` → `[…, heads]`.
    fn score(&self, x: &Tensor, graph: &StarGraph) -> Tensor {
        (x.prelu(&graph.slope) * &self.attention).sum_dim_intlist(-1, false, Kind::Float)
    }

    /// Row 0: node 0 over every slot (slot 0 being its self-loop, with edge 0), from its own
    /// `l0` `[G, 1, heads, d]` and every slot's `r` `[G, K, heads, d]`; `[G, 1, heads, d]`.
    fn agent_row(&self, l0: &Tensor, r: &Tensor, graph: &StarGraph) -> Tensor {
        let size = r.size();
        let e_out = self.w_e.forward(&graph.outgoing).reshape(&size);
        let alpha =
            (self.score(&(l0 + r + e_out), graph) + &graph.spoke_bias).softmax(1, Kind::Float);
        (alpha.unsqueeze(-1) * r).sum_dim_intlist(1, true, Kind::Float)
    }

    /// `h` `[G, K, H]` → `[G, K, H]`, zero on padding slots.
    pub(crate) fn forward(&self, h: &Tensor, graph: &StarGraph) -> Tensor {
        let (g, k, hidden) = (h.size()[0], h.size()[1], h.size()[2]);
        let (heads, d, rest) = (self.heads, self.head_dim, k - 1);
        let (l, r) = Dense::forward_pair(&self.w_l, &self.w_r, h);
        let (l, r) = (l.reshape([g, k, heads, d]), r.reshape([g, k, heads, d]));
        let (l0, r0) = (l.narrow(1, 0, 1), r.narrow(1, 0, 1));
        let (l_rest, r_rest) = (l.narrow(1, 1, rest), r.narrow(1, 1, rest));
        let out0 = self.agent_row(&l0, &r, graph);

        // Rows j ≥ 1: a two-way softmax between the self-loop and the edge to node 0, which is
        // σ(e_j0 − e_jj); a closed edge gets weight exactly 0.
        let e_in = self.w_e.forward(&graph.incoming).view([g, rest, heads, d]);
        let self_loop = self.score(&(&l_rest + &r_rest), graph);
        let hub = self.score(&(&l_rest + &r0 + e_in), graph);
        let alpha_hub = (hub - self_loop).sigmoid() * &graph.hub_open;
        let out_rest = &r_rest + alpha_hub.unsqueeze(-1) * (r0 - &r_rest);

        let out = Tensor::cat(&[out0, out_rest], 1).reshape([g, k, hidden]);
        (out + &self.bias + h).elu() * &graph.keep
    }

    /// Node 0's row of [`forward`](Self::forward) alone, `[G, H]`: all the last layer needs,
    /// for a fraction of the work.
    pub(crate) fn forward_agent(&self, h: &Tensor, graph: &StarGraph) -> Tensor {
        let (g, k, hidden) = (h.size()[0], h.size()[1], h.size()[2]);
        let (heads, d) = (self.heads, self.head_dim);
        let h0 = h.select(1, 0);
        let l0 = self.w_l.forward(&h0).view([g, 1, heads, d]);
        let r = self.w_r.forward(h).view([g, k, heads, d]);
        let out0 = self.agent_row(&l0, &r, graph).reshape([g, hidden]);
        (out0 + &self.bias + h0).elu() * &graph.agent_keep
    }
}
