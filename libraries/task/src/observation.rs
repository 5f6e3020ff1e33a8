//! Agent `i`'s observation: its one-hop graph as fixed-size padded arrays with a mask, ready to
//! be stacked into a batch for the GNN.
//!
//! The builder takes plain data the agent has ([`ObservationInput`]): its own position and last
//! action, the neighbours it hears (from *their own* messages), and the target positions it senses.
//! It never sees the arena, so the world, the agent process and the reference runner build
//! identical observations from the same facts.
//!
//! # Layout
//! `max_nodes = N + 2` node slots. Node 0 is agent `i` itself; then the neighbours it hears, by
//! ascending id; then T1 if it is within radio range of `i`, then T2 if it is; then padding (all
//! zeros, mask `false`). All positions are normalized arena units; all values `f32`.
//!
//! Node features ([`node`] holds the offsets), `node_features = 11`, plus 1 with
//! [`FilterFeature::Node`], plus `N` with [`IdEncoding::OneHot`]:
//!
//! | offset | dims | feature |
//! |---|---|---|
//! | 0 | 1 | id: `(k + 1)/N` for agent `k`, 0 for a target |
//! | 1 | 2 | position `(x, y)` |
//! | 3 | 2 | last action `(a_x, a_y)` ∈ {−1, 0, 1}² (0 for a target) |
//! | 5 | 2 | T1's position, as agent `i` senses it: the same in every node, or with [`TargetFrame::Relative`] `T1 − p_k` for node `k` |
//! | 7 | 2 | T2's position, likewise |
//! | 9 | 2 | entity type one-hot `(agent, target)` |
//! | 11 | 1 | *Node only:* `S_k`, 1 if agent `k` was blocked by the filter in the last decision step (0 for a target) |
//! | 11 or 12 | N | *One-hot id only:* 1 at `k` for agent `k` (all 0 for a target) |
//!
//! The optional blocks come last so that every other offset is the same in every configuration.
//!
//! Edge features ([`edge`] holds the offsets): one edge per node slot, from `i` to that node (edge 0
//! is `i`'s self-loop), `edge_features = 3`, or 4 with [`FilterFeature::Edge`]:
//!
//! | offset | dims | feature |
//! |---|---|---|
//! | 0 | 2 | `Δp = p_k − p_i` |
//! | 2 | 1 | distance `‖Δp‖` |
//! | 3 | 1 | *Edge only:* `S_ik`, 1 if neighbour `k` blocked an update of `i` in the last decision step (0 for the self-loop and targets) |
//!
//! Arrays are row-major: `nodes[k * node_features + f]`, `edges[k * edge_features + f]`,
//! `mask[k]`.

use nalgebra::Vector2;

use crate::action::Action;
use crate::config::{
    FilterFeature, IdEncoding, ObservationConfig, TARGETS, TargetFrame, TaskConfig,
};
use crate::radio::{MAX_ENTITIES, in_range};

/// Node feature offsets.
pub mod node {
    /// Normalized id.
    pub const ID: usize = 0;
    /// Position `(x, y)`.
    pub const POSITION: usize = 1;
    /// Last action `(a_x, a_y)`.
    pub const LAST_ACTION: usize = 3;
    /// T1's position.
    pub const T1: usize = 5;
    /// T2's position.
    pub const T2: usize = 7;
    /// One-hot: agent.
    pub const IS_AGENT: usize = 9;
    /// One-hot: target.
    pub const IS_TARGET: usize = 10;
    /// `S_k` (only with the node filter feature).
    pub const FILTER: usize = 11;
    /// Features without the filter feature.
    pub const BASE: usize = 11;
}

/// Edge feature offsets.
pub mod edge {
    /// `Δp = p_k − p_i`.
    pub const DELTA: usize = 0;
    /// `‖Δp‖`.
    pub const DISTANCE: usize = 2;
    /// `S_ik` (only with the edge filter feature).
    pub const FILTER: usize = 3;
    /// Features without the filter feature.
    pub const BASE: usize = 3;
}

/// Node feature dimension for an observation configuration of a task with `agents` agents.
pub fn node_features(config: &ObservationConfig, agents: usize) -> usize {
    one_hot_id_offset(config)
        + if config.id == IdEncoding::OneHot {
            agents
        } else {
            0
        }
}

/// Where the one-hot id block starts (with [`IdEncoding::OneHot`]).
fn one_hot_id_offset(config: &ObservationConfig) -> usize {
    node::BASE + usize::from(config.filter_feature == FilterFeature::Node)
}

/// Edge feature dimension for an observation configuration.
pub fn edge_features(config: &ObservationConfig) -> usize {
    edge::BASE + usize::from(config.filter_feature == FilterFeature::Edge)
}

/// A neighbour as agent `i` hears it, from that neighbour's own messages (and, for `blocked_me`,
/// from `i`'s own filter decisions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeighbourView {
    /// Its agent id.
    pub id: usize,
    /// Its position, normalized.
    pub position: Vector2<f64>,
    /// The action it took in the last decision step.
    pub last_action: Action,
    /// It blocked an update of agent `i` in the last decision step (`S_ik`).
    pub blocked_me: bool,
    /// It was blocked by anyone in the last decision step (its own `S_k`).
    pub triggered: bool,
}

/// Everything agent `i` observes at a decision step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservationInput<'a> {
    /// Its id, in `0..N`.
    pub agent: usize,
    /// Its position, normalized.
    pub position: Vector2<f64>,
    /// The action it took in the last decision step.
    pub last_action: Action,
    /// It was blocked by the filter in the last decision step.
    pub triggered: bool,
    /// The agents it hears, any order.
    pub neighbours: &'a [NeighbourView],
    /// Sensed target positions `[T1, T2]`, normalized.
    pub targets: [Vector2<f64>; 2],
}

/// Why an observation could not be built from what the agent heard.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ObservationError {
    /// An id (own or a neighbour's) is not an agent of this task.
    #[error("agent id {id} is not in 0..{agents}")]
    UnknownAgent {
        /// The id.
        id: usize,
        /// `N`.
        agents: usize,
    },
    /// The agent is listed as its own neighbour.
    #[error("agent {0} is listed as its own neighbour")]
    SelfAsNeighbour(usize),
    /// A neighbour is listed twice.
    #[error("neighbour {0} is listed twice")]
    DuplicateNeighbour(usize),
}

/// The shape of every observation of a task, and its builder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservationLayout {
    agents: usize,
    radio_range: f64,
    filter_feature: FilterFeature,
    target_frame: TargetFrame,
    /// Offset of the one-hot id block, if ids are one-hot.
    one_hot_id: Option<usize>,
    node_features: usize,
    edge_features: usize,
}

/// One agent's observation (see the module docs for the layout).
#[derive(Debug, Clone, PartialEq)]
pub struct LocalGraph {
    max_nodes: usize,
    node_features: usize,
    edge_features: usize,
    nodes: Vec<f32>,
    edges: Vec<f32>,
    mask: Vec<bool>,
}

impl ObservationLayout {
    /// The layout of a task's observations.
    pub fn new(config: &TaskConfig) -> Self {
        Self {
            agents: config.agents,
            radio_range: config.radio_range,
            filter_feature: config.observation.filter_feature,
            target_frame: config.observation.targets,
            one_hot_id: (config.observation.id == IdEncoding::OneHot)
                .then(|| one_hot_id_offset(&config.observation)),
            node_features: node_features(&config.observation, config.agents),
            edge_features: edge_features(&config.observation),
        }
    }

    /// Node slots, `N + 2`.
    pub fn max_nodes(&self) -> usize {
        self.agents + TARGETS
    }

    /// Features per node.
    pub fn node_features(&self) -> usize {
        self.node_features
    }

    /// Features per edge.
    pub fn edge_features(&self) -> usize {
        self.edge_features
    }

    /// An all-padding observation of this layout, to [`fill`](Self::fill).
    pub fn empty(&self) -> LocalGraph {
        let n = self.max_nodes();
        LocalGraph {
            max_nodes: n,
            node_features: self.node_features,
            edge_features: self.edge_features,
            nodes: vec![0.0; n * self.node_features],
            edges: vec![0.0; n * self.edge_features],
            mask: vec![false; n],
        }
    }

    /// Builds a new observation.
    pub fn build(&self, input: &ObservationInput<'_>) -> Result<LocalGraph, ObservationError> {
        let mut graph = self.empty();
        self.fill(input, &mut graph)?;
        Ok(graph)
    }

    /// Builds an observation into `graph`, reusing its buffers (no allocation when `graph` has
    /// this layout). On error `graph` is left all padding.
    pub fn fill(
        &self,
        input: &ObservationInput<'_>,
        graph: &mut LocalGraph,
    ) -> Result<(), ObservationError> {
        if graph.max_nodes != self.max_nodes()
            || graph.node_features != self.node_features
            || graph.edge_features != self.edge_features
        {
            *graph = self.empty();
        } else {
            graph.nodes.fill(0.0);
            graph.edges.fill(0.0);
            graph.mask.fill(false);
        }
        let order = self.neighbour_order(input)?;
        let origin = input.position;
        let mut slot = 0;
        let mut push = |graph: &mut LocalGraph, entity: Entity| {
            self.write(graph, slot, origin, input.targets, entity);
            slot += 1;
        };
        push(
            graph,
            Entity::Agent {
                id: input.agent,
                position: origin,
                last_action: input.last_action,
                triggered: input.triggered,
                blocked_me: false,
            },
        );
        for &index in order.iter().take_while(|&&i| i != NONE) {
            let n = &input.neighbours[usize::from(index)];
            push(
                graph,
                Entity::Agent {
                    id: n.id,
                    position: n.position,
                    last_action: n.last_action,
                    triggered: n.triggered,
                    blocked_me: n.blocked_me,
                },
            );
        }
        for target in input.targets {
            if in_range(origin, target, self.radio_range) {
                push(graph, Entity::Target { position: target });
            }
        }
        Ok(())
    }

    /// Indices into `input.neighbours` by ascending id, `NONE`-terminated; validates the ids.
    fn neighbour_order(
        &self,
        input: &ObservationInput<'_>,
    ) -> Result<[u8; MAX_ENTITIES], ObservationError> {
        let agents = self.agents;
        let known = |id: usize| {
            if id < agents {
                Ok(id)
            } else {
                Err(ObservationError::UnknownAgent { id, agents })
            }
        };
        known(input.agent)?;
        let mut by_id = [NONE; MAX_ENTITIES];
        for (index, n) in input.neighbours.iter().enumerate() {
            let id = known(n.id)?;
            if id == input.agent {
                return Err(ObservationError::SelfAsNeighbour(id));
            }
            if by_id[id] != NONE {
                return Err(ObservationError::DuplicateNeighbour(id));
            }
            // Distinct ids below N ≤ 62 bound the index, so it fits a u8.
            by_id[id] = index as u8;
        }
        let mut order = [NONE; MAX_ENTITIES];
        for (slot, &index) in order.iter_mut().zip(by_id.iter().filter(|&&i| i != NONE)) {
            *slot = index;
        }
        Ok(order)
    }

    fn write(
        &self,
        graph: &mut LocalGraph,
        slot: usize,
        origin: Vector2<f64>,
        targets: [Vector2<f64>; 2],
        entity: Entity,
    ) {
        let (position, filter_node, filter_edge) = match entity {
            Entity::Agent {
                position,
                triggered,
                blocked_me,
                ..
            } => (position, triggered, blocked_me),
            Entity::Target { position } => (position, false, false),
        };
        let node = &mut graph.nodes[slot * self.node_features..(slot + 1) * self.node_features];
        match entity {
            Entity::Agent {
                id, last_action, ..
            } => {
                node[node::ID] = ((id + 1) as f64 / self.agents as f64) as f32;
                let (a_x, a_y) = last_action.axes();
                node[node::LAST_ACTION] = f32::from(a_x);
                node[node::LAST_ACTION + 1] = f32::from(a_y);
                node[node::IS_AGENT] = 1.0;
                if let Some(offset) = self.one_hot_id {
                    node[offset + id] = 1.0;
                }
            }
            Entity::Target { .. } => node[node::IS_TARGET] = 1.0,
        }
        write_pair(node, node::POSITION, position);
        let frame = match self.target_frame {
            TargetFrame::Absolute => Vector2::zeros(),
            TargetFrame::Relative => position,
        };
        write_pair(node, node::T1, targets[0] - frame);
        write_pair(node, node::T2, targets[1] - frame);
        if self.filter_feature == FilterFeature::Node {
            node[node::FILTER] = f32::from(u8::from(filter_node));
        }
        let edge = &mut graph.edges[slot * self.edge_features..(slot + 1) * self.edge_features];
        let delta = position - origin;
        write_pair(edge, edge::DELTA, delta);
        edge[edge::DISTANCE] = delta.norm() as f32;
        if self.filter_feature == FilterFeature::Edge {
            edge[edge::FILTER] = f32::from(u8::from(filter_edge));
        }
        graph.mask[slot] = true;
    }
}

const NONE: u8 = u8::MAX;

/// What one node slot describes.
#[derive(Debug, Clone, Copy)]
enum Entity {
    Agent {
        id: usize,
        position: Vector2<f64>,
        last_action: Action,
        triggered: bool,
        blocked_me: bool,
    },
    Target {
        position: Vector2<f64>,
    },
}

fn write_pair(features: &mut [f32], offset: usize, v: Vector2<f64>) {
    features[offset] = v.x as f32;
    features[offset + 1] = v.y as f32;
}

impl LocalGraph {
    /// Node slots.
    pub fn max_nodes(&self) -> usize {
        self.max_nodes
    }
    /// Features per node.
    pub fn node_features(&self) -> usize {
        self.node_features
    }
    /// Features per edge.
    pub fn edge_features(&self) -> usize {
        self.edge_features
    }
    /// All node features, row-major `[max_nodes × node_features]`.
    pub fn nodes(&self) -> &[f32] {
        &self.nodes
    }
    /// All edge features, row-major `[max_nodes × edge_features]`.
    pub fn edges(&self) -> &[f32] {
        &self.edges
    }
    /// Which slots hold a node.
    pub fn mask(&self) -> &[bool] {
        &self.mask
    }
    /// The features of node slot `k`.
    pub fn node(&self, k: usize) -> &[f32] {
        &self.nodes[k * self.node_features..(k + 1) * self.node_features]
    }
    /// The features of the edge from agent `i` to node slot `k`.
    pub fn edge(&self, k: usize) -> &[f32] {
        &self.edges[k * self.edge_features..(k + 1) * self.edge_features]
    }
    /// Number of real (unpadded) nodes.
    pub fn node_count(&self) -> usize {
        self.mask.iter().filter(|&&m| m).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(feature: FilterFeature) -> TaskConfig {
        TaskConfig {
            agents: 4,
            observation: ObservationConfig {
                filter_feature: feature,
                ..ObservationConfig::default()
            },
            ..TaskConfig::default()
        }
    }

    fn approx(a: f32, b: f64) -> bool {
        (f64::from(a) - b).abs() < 1e-6
    }

    fn neighbours() -> [NeighbourView; 2] {
        let action = |x, y| Action::from_axes(x, y).unwrap();
        [
            NeighbourView {
                id: 3,
                position: Vector2::new(0.6, 0.5),
                last_action: action(1, 0),
                blocked_me: true,
                triggered: false,
            },
            NeighbourView {
                id: 0,
                position: Vector2::new(0.4, 0.45),
                last_action: action(-1, 1),
                blocked_me: false,
                triggered: true,
            },
        ]
    }

    fn input(neighbours: &[NeighbourView]) -> ObservationInput<'_> {
        ObservationInput {
            agent: 1,
            position: Vector2::new(0.5, 0.5),
            last_action: Action::STAY,
            triggered: true,
            neighbours,
            // T1 in range (0.15 away), T2 out of range.
            targets: [Vector2::new(0.5, 0.65), Vector2::new(0.9, 0.9)],
        }
    }

    #[test]
    fn dimensions_follow_the_filter_feature() {
        for (feature, n, e) in [
            (FilterFeature::None, 11, 3),
            (FilterFeature::Edge, 11, 4),
            (FilterFeature::Node, 12, 3),
        ] {
            let layout = ObservationLayout::new(&config(feature));
            assert_eq!(
                (
                    layout.max_nodes(),
                    layout.node_features(),
                    layout.edge_features()
                ),
                (6, n, e)
            );
            let graph = layout.empty();
            assert_eq!(graph.nodes().len(), 6 * n);
            assert_eq!(graph.edges().len(), 6 * e);
        }
    }

    #[test]
    fn nodes_are_self_then_neighbours_by_id_then_visible_targets_then_padding() {
        let layout = ObservationLayout::new(&config(FilterFeature::Edge));
        let n = neighbours();
        let g = layout.build(&input(&n)).unwrap();
        assert_eq!(g.mask(), &[true, true, true, true, false, false]);
        assert_eq!(g.node_count(), 4);
        // Node 0: agent 1 of 4 itself.
        let own = g.node(0);
        assert!(approx(own[node::ID], 0.5));
        assert!(approx(own[node::POSITION], 0.5) && approx(own[node::POSITION + 1], 0.5));
        assert!(approx(own[node::LAST_ACTION], 0.0) && approx(own[node::LAST_ACTION + 1], 0.0));
        assert!(approx(own[node::IS_AGENT], 1.0) && approx(own[node::IS_TARGET], 0.0));
        assert!(g.edge(0).iter().all(|&v| approx(v, 0.0)));
        // Node 1: agent 0 (listed second, lower id).
        let a0 = g.node(1);
        assert!(approx(a0[node::ID], 0.25));
        assert!(approx(a0[node::LAST_ACTION], -1.0) && approx(a0[node::LAST_ACTION + 1], 1.0));
        let e = g.edge(1);
        assert!(approx(e[edge::DELTA], -0.1) && approx(e[edge::DELTA + 1], -0.05));
        assert!(approx(e[edge::DISTANCE], (0.01f64 + 0.0025).sqrt()));
        assert!(approx(e[edge::FILTER], 0.0));
        // Node 2: agent 3, which blocked agent 1.
        assert!(approx(g.node(2)[node::ID], 1.0));
        assert!(approx(g.edge(2)[edge::FILTER], 1.0));
        // Node 3: T1; T2 is out of range.
        let t1 = g.node(3);
        assert!(approx(t1[node::ID], 0.0) && approx(t1[node::IS_TARGET], 1.0));
        assert!(approx(t1[node::IS_AGENT], 0.0) && approx(t1[node::LAST_ACTION], 0.0));
        assert!(approx(g.edge(3)[edge::DISTANCE], 0.15));
        // Every node carries the sensed target positions; padding is zero.
        for k in 0..4 {
            let f = g.node(k);
            assert!(approx(f[node::T1 + 1], 0.65) && approx(f[node::T2], 0.9));
        }
        for k in 4..6 {
            assert!(g.node(k).iter().chain(g.edge(k)).all(|&v| approx(v, 0.0)));
        }
    }

    #[test]
    fn one_hot_ids_and_relative_targets_leave_every_other_feature_alone() {
        let n = neighbours();
        for filter_feature in [FilterFeature::Edge, FilterFeature::Node] {
            let plain = ObservationLayout::new(&config(filter_feature))
                .build(&input(&n))
                .unwrap();
            let mut task = config(filter_feature);
            task.observation.id = IdEncoding::OneHot;
            task.observation.targets = TargetFrame::Relative;
            let layout = ObservationLayout::new(&task);
            assert_eq!(layout.node_features(), plain.node_features() + 4);
            let g = layout.build(&input(&n)).unwrap();
            assert_eq!((g.mask(), g.edges()), (plain.mask(), plain.edges()));
            let base = plain.node_features();
            // Self (1), agent 0, agent 3, T1, padding, padding.
            let hot = [Some(1), Some(0), Some(3), None, None, None];
            for (k, hot) in hot.into_iter().enumerate() {
                let (f, p) = (g.node(k), plain.node(k));
                let block: Vec<f32> = (0..4).map(|j| f32::from(hot == Some(j))).collect();
                assert_eq!(&f[base..], block.as_slice(), "node {k}");
                for j in (0..base).filter(|j| !(node::T1..node::T2 + 2).contains(j)) {
                    assert_eq!(f[j].to_bits(), p[j].to_bits(), "node {k} feature {j}");
                }
                if !g.mask()[k] {
                    assert!(f.iter().all(|&v| v == 0.0));
                    continue;
                }
                let at = Vector2::new(
                    f64::from(p[node::POSITION]),
                    f64::from(p[node::POSITION + 1]),
                );
                for (t, target) in [(node::T1, 0.5, 0.65), (node::T2, 0.9, 0.9)]
                    .map(|(o, x, y)| (o, Vector2::new(x, y)))
                {
                    let relative = target - at;
                    assert!(
                        approx(f[t], relative.x) && approx(f[t + 1], relative.y),
                        "node {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn node_filter_feature_is_each_agents_own_flag() {
        let layout = ObservationLayout::new(&config(FilterFeature::Node));
        let n = neighbours();
        let g = layout.build(&input(&n)).unwrap();
        let flags: Vec<f32> = (0..6).map(|k| g.node(k)[node::FILTER]).collect();
        // Self (triggered), agent 0 (triggered), agent 3 (not), T1, padding.
        assert!(
            flags
                .iter()
                .zip([1.0, 1.0, 0.0, 0.0, 0.0, 0.0])
                .all(|(&f, x)| approx(f, x))
        );
        assert_eq!(g.edge(2).len(), 3);
    }

    #[test]
    fn refill_matches_a_fresh_build() {
        let layout = ObservationLayout::new(&config(FilterFeature::Edge));
        let n = neighbours();
        let mut g = layout.build(&input(&n)).unwrap();
        let alone = input(&[]);
        layout.fill(&alone, &mut g).unwrap();
        assert_eq!(g, layout.build(&alone).unwrap());
        assert_eq!(g.node_count(), 2);
        // A graph of another layout is reshaped.
        let mut other = ObservationLayout::new(&TaskConfig::default()).empty();
        layout.fill(&alone, &mut other).unwrap();
        assert_eq!(other, g);
    }

    #[test]
    fn bad_neighbour_lists_are_refused() {
        let layout = ObservationLayout::new(&config(FilterFeature::Edge));
        let mut n = neighbours();
        n[0].id = 4;
        assert_eq!(
            layout.build(&input(&n)),
            Err(ObservationError::UnknownAgent { id: 4, agents: 4 })
        );
        n[0].id = 1;
        assert_eq!(
            layout.build(&input(&n)),
            Err(ObservationError::SelfAsNeighbour(1))
        );
        n[0].id = 0;
        assert_eq!(
            layout.build(&input(&n)),
            Err(ObservationError::DuplicateNeighbour(0))
        );
    }
}
