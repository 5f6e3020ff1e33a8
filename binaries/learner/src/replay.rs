//! Sequence replay for the recurrent Q-network: whole episodes per (agent, arena), sampled as
//! fixed-length windows.
//!
//! A window of `burn_in + train_steps + n_step` steps holds `burn_in` steps of the agent's own
//! history before the first trained step, so the LSTM's state is warmed before the loss sees it
//! (R2D2's burn-in). A trained part drawn to start within the first `burn_in` steps of an episode
//! starts at the episode's first step instead, after a burn-in of padding: there the zero state
//! *is* the right state, and the loss starts the LSTM from zero when the step before the trained
//! part is padding. Steps past the episode's end are padding too (never trained); the `n_step`
//! tail exists so every trained step has its n-step target in the window.
//!
//! Only complete episodes are sampled, and whole episodes are evicted, oldest first, to keep at
//! most `capacity` transitions. Pure data, no tensors: the learner turns a [`Window`] batch into
//! tensors.
//!
//! For value decomposition (`learning.mixing = "vdn"`) the replay keeps *joint* episodes: the
//! `group` agents' episodes of one arena's episode, stored once all of them are complete, and
//! samples them together, each sample `group` windows over the same decision steps (agents in
//! ascending id), so the loss can mix their values step by step. Independent learning is the
//! group of one.

use std::collections::{HashMap, VecDeque};

use rand::Rng;
use swarmbridge_protocol::learning::Transition;
use swarmbridge_protocol::lock::AgentId;
use swarmbridge_protocol::swarm::ArenaId;

/// Sizes of one observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    /// Node slots.
    pub max_nodes: usize,
    /// Features per node.
    pub node_features: usize,
    /// Features per edge.
    pub edge_features: usize,
}

impl Shape {
    fn nodes(&self) -> usize {
        self.max_nodes * self.node_features
    }
    fn edges(&self) -> usize {
        self.max_nodes * self.edge_features
    }
}

/// Why a transition was not stored.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    /// Its observation does not have this replay's shape (another experiment's agent?).
    #[error(
        "observation of {nodes} node and {edges} edge values, expected {want_nodes} and {want_edges}"
    )]
    Shape {
        /// Node values received.
        nodes: usize,
        /// Edge values received.
        edges: usize,
        /// Node values expected.
        want_nodes: usize,
        /// Edge values expected.
        want_edges: usize,
    },
    /// It does not continue its (agent, arena)'s episode: a transition was lost before it. The
    /// partial episode is discarded, as a sequence with a hole would teach the LSTM a history
    /// that never happened.
    #[error("decision step {got} of episode {episode} does not follow step {expected}")]
    Gap {
        /// Its episode.
        episode: u32,
        /// Its decision step.
        got: u32,
        /// The step expected.
        expected: u32,
    },
}

#[derive(Debug, Clone, Default)]
struct Episode {
    number: u32,
    nodes: Vec<f32>,
    edges: Vec<f32>,
    mask: Vec<bool>,
    actions: Vec<i64>,
    rewards: Vec<f32>,
    demonstrated: Vec<bool>,
    /// Discounted return from each step to the episode's end, filled when it completes.
    returns: Vec<f32>,
}

impl Episode {
    fn len(&self) -> usize {
        self.actions.len()
    }

    /// Fills `returns` from the rewards, last step first.
    fn discount(&mut self, gamma: f32) {
        let mut ret = 0.0;
        self.returns = vec![0.0; self.rewards.len()];
        for (r, reward) in self.returns.iter_mut().zip(&self.rewards).rev() {
            ret = reward + gamma * ret;
            *r = ret;
        }
    }
}

/// One arena episode's complete episodes of `group` agents, by ascending agent id; all have the
/// same length.
#[derive(Debug)]
struct Joint {
    members: Vec<Episode>,
}

impl Joint {
    fn len(&self) -> usize {
        self.members.first().map_or(0, Episode::len)
    }
}

/// Replay of complete episodes.
#[derive(Debug)]
pub struct Replay {
    shape: Shape,
    capacity: usize,
    reward_scale: f32,
    /// Discount of the returns kept for each step.
    gamma: f32,
    /// Episodes of this length were cut by their time limit, not ended (`None`: every end is
    /// terminal).
    cut_at: Option<usize>,
    /// Agents whose episodes are stored and sampled together.
    group: usize,
    open: HashMap<(AgentId, ArenaId), Episode>,
    /// Complete episodes waiting for the rest of their group, by (arena, episode).
    waiting: HashMap<(ArenaId, u32), Vec<(AgentId, Episode)>>,
    joints: VecDeque<Joint>,
    /// Decision steps in `joints` (each `group` transitions).
    steps: usize,
}

/// A batch of windows as flat row-major arrays, `[batch][time]...`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Window {
    /// Sequences.
    pub batch: usize,
    /// Steps per sequence.
    pub time: usize,
    /// `[batch][time][slot][feature]`.
    pub nodes: Vec<f32>,
    /// `[batch][time][slot][feature]`.
    pub edges: Vec<f32>,
    /// `[batch][time][slot]`.
    pub mask: Vec<bool>,
    /// `[batch][time]`.
    pub actions: Vec<i64>,
    /// Scaled rewards, `[batch][time]`.
    pub rewards: Vec<f32>,
    /// An episode's last step, when it ended in a terminal state (see [`Replay::new`]).
    pub done: Vec<bool>,
    /// A real step (false: padding before the episode's start or past its end).
    pub valid: Vec<bool>,
    /// The step's action was a demonstrator's (false on padding).
    pub demonstrated: Vec<bool>,
    /// Scaled discounted return from the step to its episode's end, `[batch][time]` (0 on
    /// padding). An episode cut by its time limit has its return up to the cut.
    pub returns: Vec<f32>,
}

impl Replay {
    /// An empty replay of at most `capacity` transitions; rewards are stored times `reward_scale`,
    /// and with each step its return to the episode's end discounted by `gamma`. An episode of
    /// `cut_at` steps was cut by its time limit: its last step is not `done`, so the loss gives
    /// no target to the steps whose return crosses it; any shorter episode ended, and its last
    /// step is `done` (`cut_at` `None`: every last step is). `group` agents' episodes of an
    /// arena's episode are stored and sampled together (1: each agent's alone).
    pub fn new(
        shape: Shape,
        capacity: usize,
        reward_scale: f64,
        gamma: f64,
        cut_at: Option<usize>,
        group: usize,
    ) -> Self {
        Self {
            shape,
            capacity,
            reward_scale: reward_scale as f32,
            gamma: gamma as f32,
            cut_at,
            group: group.max(1),
            open: HashMap::new(),
            waiting: HashMap::new(),
            joints: VecDeque::new(),
            steps: 0,
        }
    }

    /// Transitions in complete episodes (what can be sampled).
    pub fn len(&self) -> usize {
        self.steps * self.group
    }

    /// Nothing to sample yet.
    pub fn is_empty(&self) -> bool {
        self.steps == 0
    }

    /// Complete episodes held (each agent's counts once).
    pub fn episodes(&self) -> usize {
        self.joints.len() * self.group
    }

    /// Adds agent `agent`'s transition.
    pub fn push(&mut self, agent: AgentId, t: &Transition) -> Result<(), Refused> {
        let shape = self.shape;
        if t.nodes.len() != shape.nodes() || t.edges.len() != shape.edges() {
            return Err(Refused::Shape {
                nodes: t.nodes.len(),
                edges: t.edges.len(),
                want_nodes: shape.nodes(),
                want_edges: shape.edges(),
            });
        }
        let key = (agent, t.arena);
        let open = self.open.entry(key).or_default();
        let expected = if open.number == t.episode {
            open.len() as u32
        } else {
            0
        };
        if t.decision_step != expected {
            self.open.remove(&key);
            return Err(Refused::Gap {
                episode: t.episode,
                got: t.decision_step,
                expected,
            });
        }
        if t.decision_step == 0 {
            *open = Episode {
                number: t.episode,
                ..Episode::default()
            };
        }
        open.nodes.extend_from_slice(&t.nodes);
        open.edges.extend_from_slice(&t.edges);
        open.mask
            .extend((0..shape.max_nodes).map(|k| t.mask & (1 << k) != 0));
        open.actions.push(i64::from(t.action));
        open.rewards.push(t.reward * self.reward_scale);
        open.demonstrated.push(t.demonstrated);
        if t.last
            && let Some(done) = self.open.remove(&key)
        {
            self.complete(agent, t.arena, done);
        }
        Ok(())
    }

    /// Stores a complete episode, or keeps it until the rest of its group is complete.
    fn complete(&mut self, agent: AgentId, arena: ArenaId, mut episode: Episode) {
        episode.discount(self.gamma);
        let number = episode.number;
        let joint = if self.group == 1 {
            Joint {
                members: vec![episode],
            }
        } else {
            // A group member that never completes (its transitions were lost) would hold the
            // others forever: an arena's episodes end in order, so two episodes on, give up.
            self.waiting
                .retain(|&(a, n), _| a != arena || n.saturating_add(2) > number);
            let members = self.waiting.entry((arena, number)).or_default();
            members.push((agent, episode));
            if members.len() < self.group {
                return;
            }
            let Some(mut members) = self.waiting.remove(&(arena, number)) else {
                return;
            };
            members.sort_by_key(|&(agent, _)| agent);
            let len = members[0].1.len();
            if members.iter().any(|(_, e)| e.len() != len) {
                // Agents of one arena decide every step together; lengths that differ mean a
                // confused sender, and windows over different steps cannot be mixed.
                return;
            }
            Joint {
                members: members.into_iter().map(|(_, e)| e).collect(),
            }
        };
        self.steps += joint.len();
        self.joints.push_back(joint);
        while self.len() > self.capacity {
            match self.joints.pop_front() {
                Some(old) => self.steps -= old.len(),
                None => break,
            }
        }
    }

    /// `batch` samples of `burn_in + train_steps + n_step` steps, the first trained step of each
    /// drawn uniformly over every stored decision step; each sample is `group` windows (one per
    /// agent, ascending id, the same steps), so the result has `batch × group` windows. `None`
    /// while the replay is empty.
    pub fn sample(
        &self,
        rng: &mut impl Rng,
        batch: usize,
        burn_in: usize,
        train_steps: usize,
        n_step: usize,
    ) -> Option<Window> {
        if self.steps == 0 {
            return None;
        }
        let time = burn_in + train_steps + n_step;
        let shape = self.shape;
        let windows = batch * self.group;
        let mut w = Window {
            batch: windows,
            time,
            ..Window::default()
        };
        w.nodes.reserve(windows * time * shape.nodes());
        w.edges.reserve(windows * time * shape.edges());
        for _ in 0..batch {
            let mut index = rng.random_range(0..self.steps);
            let joint = self.joints.iter().find(|j| {
                if index < j.len() {
                    true
                } else {
                    index -= j.len();
                    false
                }
            })?;
            for episode in &joint.members {
                self.window(&mut w, episode, index, burn_in, time);
            }
        }
        Some(w)
    }

    /// Appends to `w` the window of `episode` whose first trained step is `index`.
    fn window(&self, w: &mut Window, episode: &Episode, index: usize, burn_in: usize, time: usize) {
        let shape = self.shape;
        let terminal = self.cut_at != Some(episode.len());
        // Episode step at window position 0; negative positions are padding.
        let start = if index < burn_in {
            -(burn_in as isize)
        } else {
            (index - burn_in) as isize
        };
        for p in 0..time {
            match usize::try_from(start + p as isize) {
                Ok(step) if step < episode.len() => {
                    let (n, e, k) = (shape.nodes(), shape.edges(), shape.max_nodes);
                    w.nodes
                        .extend_from_slice(&episode.nodes[step * n..(step + 1) * n]);
                    w.edges
                        .extend_from_slice(&episode.edges[step * e..(step + 1) * e]);
                    w.mask
                        .extend_from_slice(&episode.mask[step * k..(step + 1) * k]);
                    w.actions.push(episode.actions[step]);
                    w.rewards.push(episode.rewards[step]);
                    w.done.push(terminal && step + 1 == episode.len());
                    w.valid.push(true);
                    w.demonstrated.push(episode.demonstrated[step]);
                    w.returns.push(episode.returns[step]);
                }
                _ => {
                    w.nodes.extend(std::iter::repeat_n(0.0, shape.nodes()));
                    w.edges.extend(std::iter::repeat_n(0.0, shape.edges()));
                    w.mask.extend(std::iter::repeat_n(false, shape.max_nodes));
                    w.actions.push(0);
                    w.rewards.push(0.0);
                    w.done.push(false);
                    w.valid.push(false);
                    w.demonstrated.push(false);
                    w.returns.push(0.0);
                }
            }
        }
    }
}

#[cfg(test)]
// Stored values are copied, never computed: exact comparison is the point.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const SHAPE: Shape = Shape {
        max_nodes: 2,
        node_features: 1,
        edge_features: 1,
    };

    fn t(arena: u16, episode: u32, step: u32, last: bool) -> Transition {
        // The node value encodes (episode, step) so windows can be checked against their source.
        let v = (episode * 1000 + step) as f32;
        Transition {
            arena,
            episode,
            decision_step: step,
            nodes: vec![v, 0.0],
            edges: vec![0.0, 0.0],
            mask: 0b01,
            action: (step % 9) as u8,
            reward: step as f32,
            last,
            weights_version: 0,
            demonstrated: step.is_multiple_of(3),
        }
    }

    fn episode(r: &mut Replay, agent: AgentId, arena: u16, number: u32, len: u32) {
        for s in 0..len {
            r.push(agent, &t(arena, number, s, s + 1 == len)).unwrap();
        }
    }

    #[test]
    fn only_complete_episodes_are_sampled_and_the_oldest_go_first() {
        let mut r = Replay::new(SHAPE, 25, 1.0, 0.5, None, 1);
        r.push(0, &t(0, 0, 0, false)).unwrap();
        assert!(r.is_empty(), "an open episode is not sampled");
        episode(&mut r, 1, 0, 0, 10);
        episode(&mut r, 1, 0, 1, 10);
        assert_eq!((r.len(), r.episodes()), (20, 2));
        episode(&mut r, 1, 0, 2, 10);
        assert_eq!((r.len(), r.episodes()), (20, 2), "episode 0 evicted");
    }

    #[test]
    fn a_gap_discards_the_partial_episode() {
        let mut r = Replay::new(SHAPE, 100, 1.0, 0.5, None, 1);
        r.push(0, &t(0, 0, 0, false)).unwrap();
        assert!(matches!(
            r.push(0, &t(0, 0, 2, false)),
            Err(Refused::Gap { .. })
        ));
        assert!(r.push(0, &t(0, 0, 3, true)).is_err(), "still no step 1");
        episode(&mut r, 0, 0, 1, 5);
        assert_eq!(r.len(), 5, "the next episode is whole again");
        let bad = Transition {
            nodes: vec![0.0; 3],
            ..t(0, 2, 0, false)
        };
        assert!(matches!(r.push(0, &bad), Err(Refused::Shape { .. })));
    }

    #[test]
    fn an_episode_cut_by_its_time_limit_has_no_done() {
        let mut r = Replay::new(SHAPE, 1000, 1.0, 0.5, Some(12), 1);
        episode(&mut r, 0, 0, 0, 12);
        episode(&mut r, 1, 0, 1, 5);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let (mut cut_ends, mut ended) = (0, 0);
        for _ in 0..300 {
            let w = r.sample(&mut rng, 1, 0, 4, 1).unwrap();
            for p in (0..w.time).filter(|&p| w.valid[p]) {
                let v = w.nodes[p * 2] as u32;
                match v {
                    11 => cut_ends += 1,
                    1004 => ended += 1,
                    _ => {}
                }
                assert_eq!(
                    w.done[p],
                    v == 1004,
                    "step {v}: only the early end is terminal"
                );
            }
        }
        assert!(cut_ends > 0 && ended > 0, "{cut_ends} {ended}");
    }

    #[test]
    fn a_group_is_stored_when_all_its_agents_are_done_and_sampled_together() {
        let mut r = Replay::new(SHAPE, 1000, 1.0, 0.5, None, 3);
        // Arena 1, episode 4: agents finish in any order; an arena's other episode waits apart.
        episode(&mut r, 2, 1, 4, 6);
        episode(&mut r, 0, 1, 4, 6);
        episode(&mut r, 0, 2, 4, 6);
        assert!(r.is_empty(), "two of three agents done");
        episode(&mut r, 1, 1, 4, 6);
        assert_eq!((r.len(), r.episodes()), (18, 3));
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..50 {
            let w = r.sample(&mut rng, 2, 1, 2, 1).unwrap();
            assert_eq!((w.batch, w.time), (6, 4));
            for sample in 0..2 {
                let steps = |window: usize| -> Vec<Option<f32>> {
                    (0..w.time)
                        .map(|p| {
                            let at = window * w.time + p;
                            w.valid[at].then_some(w.nodes[at * 2])
                        })
                        .collect()
                };
                let first = steps(sample * 3);
                for agent in 1..3 {
                    assert_eq!(
                        steps(sample * 3 + agent),
                        first,
                        "same steps for every agent"
                    );
                }
            }
        }
        // An agent whose episode never completes does not hold its arena's later episodes.
        episode(&mut r, 0, 1, 5, 6);
        for number in 6..9 {
            for agent in 0..3 {
                episode(&mut r, agent, 1, number, 6);
            }
        }
        assert_eq!(r.episodes(), 12, "episodes 4, 6, 7, 8");
        assert!(r.waiting.len() <= 2, "{:?}", r.waiting.keys());
    }

    #[test]
    fn windows_burn_in_train_and_pad() {
        let mut r = Replay::new(SHAPE, 1000, 0.5, 0.5, None, 1);
        episode(&mut r, 0, 3, 7, 12);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (burn_in, train, n) = (3, 4, 2);
        let mut firsts = std::collections::HashSet::new();
        for _ in 0..300 {
            let w = r.sample(&mut rng, 1, burn_in, train, n).unwrap();
            assert_eq!(w.time, 9);
            let steps: Vec<Option<u32>> = (0..w.time)
                .map(|p| w.valid[p].then(|| w.nodes[p * 2] as u32 - 7000))
                .collect();
            let first = steps[burn_in].expect("the first trained step is real");
            firsts.insert(first);
            for (p, s) in steps.iter().enumerate() {
                let step = first as isize + p as isize - burn_in as isize;
                match s {
                    Some(s) => {
                        assert_eq!(*s as isize, step, "consecutive steps");
                        assert_eq!(w.rewards[p], *s as f32 * 0.5, "scaled");
                        assert_eq!(w.done[p], *s == 11);
                        assert_eq!(
                            w.demonstrated[p],
                            s.is_multiple_of(3),
                            "the step's own mark"
                        );
                        // Σ_{k ≥ s} γ^(k − s) r_k to the episode's end, γ 0.5.
                        let ret: f64 = (*s..12)
                            .map(|k| 0.5f64.powi((k - s) as i32) * f64::from(k) * 0.5)
                            .sum();
                        assert!(
                            (f64::from(w.returns[p]) - ret).abs() < 1e-5,
                            "step {s}: return {} against {ret}",
                            w.returns[p]
                        );
                    }
                    None => {
                        assert!(!(0..12).contains(&step), "padding only outside: {step}");
                        assert!(!w.demonstrated[p], "padding is no demonstration");
                        assert_eq!(w.returns[p], 0.0, "padding has no return");
                    }
                }
            }
            if !w.valid[burn_in - 1] {
                assert_eq!(first, 0, "a window without history starts at step 0");
            }
        }
        assert!(firsts.contains(&0) && firsts.contains(&11), "{firsts:?}");
        assert!(
            !firsts.contains(&1) && !firsts.contains(&2),
            "early starts fold into step 0"
        );
    }
}
