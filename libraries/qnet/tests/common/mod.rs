//! Shared helpers for the integration tests: a 3-agent layout and random observations.
#![allow(dead_code, clippy::unwrap_used)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarmbridge_qnet::{GraphBatch, QNetConfig};
use swarmbridge_task::{
    Action, LocalGraph, NeighbourView, ObservationInput, ObservationLayout, TaskConfig,
};
use tch::Tensor;

/// N = 3 with the edge filter feature: K = 5 slots, 11 node features, 4 edge features.
pub fn layout() -> ObservationLayout {
    ObservationLayout::new(&TaskConfig::default())
}

/// The default network for [`layout`].
pub fn config() -> QNetConfig {
    QNetConfig::for_layout(&layout())
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn point(rng: &mut ChaCha8Rng, centre: [f64; 2], spread: f64) -> [f64; 2] {
    [
        centre[0] + rng.random_range(-spread..spread),
        centre[1] + rng.random_range(-spread..spread),
    ]
}

fn action(rng: &mut ChaCha8Rng) -> Action {
    Action::from_index(rng.random_range(0..9)).unwrap()
}

/// A random observation: a random agent hearing a random subset of the others, with targets
/// near enough that each is in range about half the time.
pub fn random_graph(rng: &mut ChaCha8Rng, layout: &ObservationLayout) -> LocalGraph {
    let agents = layout.max_nodes() - 2;
    let agent = rng.random_range(0..agents);
    let position = point(rng, [0.5, 0.5], 0.2);
    let heard: Vec<usize> = (0..agents)
        .filter(|&id| id != agent && rng.random_bool(0.6))
        .collect();
    let neighbours: Vec<NeighbourView> = heard
        .into_iter()
        .map(|id| NeighbourView {
            id,
            position: point(rng, position, 0.15).into(),
            last_action: action(rng),
            blocked_me: rng.random_bool(0.3),
            triggered: rng.random_bool(0.3),
        })
        .collect();
    let input = ObservationInput {
        agent,
        position: position.into(),
        last_action: action(rng),
        triggered: rng.random_bool(0.3),
        neighbours: &neighbours,
        targets: [
            point(rng, position, 0.25).into(),
            point(rng, position, 0.25).into(),
        ],
    };
    layout.build(&input).unwrap()
}

/// Flat arrays of many graphs, in order.
pub fn flatten(graphs: &[&LocalGraph]) -> (Vec<f32>, Vec<f32>, Vec<bool>) {
    let mut nodes = Vec::new();
    let mut edges = Vec::new();
    let mut mask = Vec::new();
    for g in graphs {
        nodes.extend_from_slice(g.nodes());
        edges.extend_from_slice(g.edges());
        mask.extend_from_slice(g.mask());
    }
    (nodes, edges, mask)
}

pub fn batch_of(config: &QNetConfig, b: usize, t: usize, graphs: &[LocalGraph]) -> GraphBatch {
    let refs: Vec<&LocalGraph> = graphs.iter().collect();
    GraphBatch::from_graphs(config, b, t, &refs).unwrap()
}

/// All values of a tensor, flat.
pub fn values(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(t.contiguous().view(-1)).unwrap()
}

pub fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}
