//! The layer as the design states it, densely over all `K × K` pairs with an adjacency mask:
//! the reference the star-structured [`GatLayer::forward`] and [`GatLayer::forward_agent`] must
//! match.
#![allow(clippy::unwrap_used)]

use tch::{Kind, Tensor};

use super::*;

/// `[G, K, K, F_e]` pair edges and `[G, K, K]` adjacency, straight from the definitions.
fn pairs_and_adjacency(mask: &Tensor, edges: &Tensor) -> (Tensor, Tensor) {
    let (g, k, fe) = (edges.size()[0], edges.size()[1], edges.size()[2]);
    let mask_v = Vec::<bool>::try_from(mask.flatten(0, -1)).unwrap();
    let edge_v = Vec::<f32>::try_from(edges.contiguous().flatten(0, -1)).unwrap();
    let (ku, feu) = (k as usize, fe as usize);
    let mut pairs = vec![0f32; g as usize * ku * ku * feu];
    let mut adj = vec![false; g as usize * ku * ku];
    for gi in 0..g as usize {
        for j in 0..ku {
            for m in 0..ku {
                let at = (gi * ku + j) * ku + m;
                let (mj, mm) = (mask_v[gi * ku + j], mask_v[gi * ku + m]);
                adj[at] = (mj && mm && (j == 0 || m == 0)) || j == m;
                let edge =
                    |slot: usize| &edge_v[(gi * ku + slot) * feu..(gi * ku + slot + 1) * feu];
                let x = &mut pairs[at * feu..(at + 1) * feu];
                if j == 0 {
                    x.copy_from_slice(edge(m));
                } else if m == 0 {
                    for (f, v) in x.iter_mut().enumerate() {
                        let sign = if f < DIRECTED_FEATURES { -1.0 } else { 1.0 };
                        *v = sign * edge(j)[f];
                    }
                }
            }
        }
    }
    (
        Tensor::from_slice(&pairs).view([g, k, k, fe]),
        Tensor::from_slice(&adj).view([g, k, k]),
    )
}

impl GatLayer {
    fn forward_dense(&self, h: &Tensor, mask: &Tensor, edges: &Tensor) -> Tensor {
        let (g, k, hidden) = (h.size()[0], h.size()[1], h.size()[2]);
        let (heads, d) = (self.heads, self.head_dim);
        let (pairs, adj) = pairs_and_adjacency(mask, edges);
        let left = self.w_l.forward(h).view([g, k, 1, heads, d]);
        let right = self.w_r.forward(h).view([g, k, heads, d]);
        let edge = self.w_e.forward(&pairs).view([g, k, k, heads, d]);
        let s = left + right.unsqueeze(1) + edge;
        let s = s.maximum(&(&s * f64::from(NEGATIVE_SLOPE)));
        let scores =
            (s * self.attention.view([1, 1, 1, heads, d])).sum_dim_intlist(-1, false, Kind::Float);
        let alpha = scores
            .masked_fill(&adj.logical_not().unsqueeze(-1), f64::NEG_INFINITY)
            .softmax(2, Kind::Float);
        let out = Tensor::einsum("gjkh,gkhd->gjhd", &[alpha, right], None::<&[i64]>)
            .reshape([g, k, hidden]);
        (out + &self.bias + h)
            .elu()
            .masked_fill(&mask.logical_not().unsqueeze(-1), 0.0)
    }
}

fn random(dims: &[i64], seed: i64) -> Tensor {
    tch::manual_seed(seed);
    Tensor::randn(dims, FLOAT_CPU)
}

#[test]
fn star_layer_matches_the_dense_definition() {
    tch::set_num_threads(1);
    for (k, seed) in [(5, 1), (6, 2), (2, 3)] {
        let (g, hidden, heads, fe) = (40, 16, 4, 4);
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let mut init = SeededInit::new(seed);
        let layer = GatLayer::new(&mut init, &vs.root(), hidden, heads, fe);
        let pattern = StarPattern::new(k, fe);
        // Random masks, node 0 included, so that every case (lone agent, empty graph) occurs.
        let mask = random(&[g, dim(k)], seed).gt(-0.3);
        let keep = mask.unsqueeze(-1);
        let edges = random(&[g, dim(k), dim(fe)], seed + 10).where_scalarother(&keep, 0.0);
        let h = random(&[g, dim(k), dim(hidden)], seed + 20).where_scalarother(&keep, 0.0);
        let star = layer.forward(&h, &pattern.graph(&mask, &edges));
        let dense = layer.forward_dense(&h, &mask, &edges);
        let agent = layer.forward_agent(&h, &pattern.graph(&mask, &edges));
        let diff = f64::try_from((star - &dense).abs().max()).unwrap();
        assert!(diff < 1e-5, "K = {k}: {diff}");
        let diff = f64::try_from((agent - dense.select(1, 0)).abs().max()).unwrap();
        assert!(diff < 1e-5, "K = {k}, node 0: {diff}");
    }
}
