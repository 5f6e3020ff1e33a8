//! The policies an agent process acts with, each choosing the actions of every ready arena in one
//! call.

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarmbridge_experiment::Demonstrations;
use swarmbridge_protocol::learning::Weights;
use swarmbridge_qnet::{QNet, QNetConfig, QNetError, RecurrentState, checkpoint};
use swarmbridge_task::action::{ACTIONS, Action};
use swarmbridge_task::observation::ObservationLayout;
use swarmbridge_task::policy::{DecisionInput, Policy, RandomPolicy, SlotHeuristic};

/// One arena's decision, as the policy sees it.
pub struct Ready<'a> {
    /// Index of the arena.
    pub arena: usize,
    /// The arena's episode.
    pub episode: u32,
    /// The decision step (0 starts an episode: the recurrent state starts afresh).
    pub decision_step: u32,
    /// What the agent knows.
    pub input: DecisionInput<'a>,
}

/// What an agent acts with.
pub enum AgentPolicy {
    /// Uniform random, one stream per arena.
    Random(Vec<RandomPolicy>),
    /// The slot heuristic.
    Slot,
    /// The shared Q-network.
    Learned(Box<LearnedPolicy>),
}

impl AgentPolicy {
    /// Actions for every ready arena, in order.
    pub fn act(&mut self, ready: &[Ready<'_>]) -> Vec<Action> {
        match self {
            Self::Random(streams) => ready
                .iter()
                .map(|r| match streams.get_mut(r.arena) {
                    Some(p) => p.act(&r.input),
                    None => Action::STAY,
                })
                .collect(),
            Self::Slot => ready.iter().map(|r| SlotHeuristic.act(&r.input)).collect(),
            Self::Learned(p) => p.act(ready),
        }
    }

    /// Whether this policy's action for `ready` is a demonstrator's (the slot heuristic's, in a
    /// demonstration episode, marked for the learner).
    pub fn demonstrates(&self, ready: &Ready<'_>) -> bool {
        match self {
            Self::Learned(p) => {
                p.demonstrations
                    .demonstrates(ready.arena, ready.episode, ready.decision_step)
            }
            _ => false,
        }
    }

    /// Weights version the actions were chosen with (0 for a non-learned policy).
    pub fn weights_version(&self) -> u64 {
        match self {
            Self::Learned(p) => p.version,
            _ => 0,
        }
    }
}

/// ε-greedy on the shared Q-network, with one recurrent state per arena.
///
/// In training it has no weights until the learner's first push and acts uniformly at random
/// meanwhile (ε = 1 is where the schedule starts anyway); in evaluation it loads a checkpoint and
/// acts greedily.
pub struct LearnedPolicy {
    config: QNetConfig,
    net: Option<QNet>,
    states: Vec<RecurrentState>,
    explore: Vec<ChaCha8Rng>,
    epsilon: f64,
    /// Of the exploring decisions, the share that follow the slot heuristic.
    slot_fraction: f64,
    /// Episodes flown by the slot heuristic as demonstrations.
    demonstrations: Demonstrations,
    version: u64,
}

impl LearnedPolicy {
    /// A policy waiting for the learner's weights.
    pub fn for_training(
        layout: &ObservationLayout,
        arenas: usize,
        seed: u64,
        agent: usize,
    ) -> Self {
        let config = QNetConfig::for_layout(layout);
        Self {
            states: vec![RecurrentState::zeros(&config); arenas],
            explore: (0..arenas)
                .map(|a| {
                    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ((a as u64) << 40) ^ 0x5eed);
                    rng.set_stream(agent as u64);
                    rng
                })
                .collect(),
            config,
            net: None,
            epsilon: 1.0,
            slot_fraction: 0.0,
            demonstrations: Demonstrations::NONE,
            version: 0,
        }
    }

    /// Explores with the slot heuristic's action in `fraction` of the exploring decisions
    /// (`learning.explore_slot_fraction`), uniformly in the rest.
    #[must_use]
    pub fn exploring_with_slot(mut self, fraction: f64) -> Self {
        self.slot_fraction = fraction;
        self
    }

    /// Flies the episodes `demonstrations` picks with the slot heuristic.
    #[must_use]
    pub fn demonstrating(mut self, demonstrations: Demonstrations) -> Self {
        self.demonstrations = demonstrations;
        self
    }

    /// A greedy policy (exploring with `epsilon`) with the online network of the checkpoint in
    /// `dir`.
    pub fn from_checkpoint(
        layout: &ObservationLayout,
        arenas: usize,
        seed: u64,
        agent: usize,
        dir: &Path,
        epsilon: f64,
    ) -> Result<Self, QNetError> {
        let mut policy = Self::for_training(layout, arenas, seed, agent);
        policy.net = Some(checkpoint::load_online(dir, &policy.config)?);
        policy.epsilon = epsilon;
        policy.version = 1;
        Ok(policy)
    }

    /// Takes a push of the learner's weights, if newer than the ones held. Called between
    /// decisions only, so that no decision mixes two versions.
    pub fn update(&mut self, weights: &Weights) -> Result<bool, QNetError> {
        if weights.version <= self.version {
            return Ok(false);
        }
        let net = self
            .net
            .get_or_insert_with(|| QNet::new(self.config.clone(), 0));
        net.load_bytes(&weights.bytes)?;
        self.version = weights.version;
        self.epsilon = weights.epsilon;
        Ok(true)
    }

    /// Weights version acted with (0: none yet).
    pub fn version(&self) -> u64 {
        self.version
    }

    fn act(&mut self, ready: &[Ready<'_>]) -> Vec<Action> {
        for r in ready {
            if r.decision_step == 0
                && let Some(state) = self.states.get_mut(r.arena)
            {
                *state = RecurrentState::zeros(&self.config);
            }
        }
        let greedy = self.net.as_ref().and_then(|net| {
            let graphs: Vec<_> = ready.iter().map(|r| r.input.observation).collect();
            let mut states: Vec<RecurrentState> = ready
                .iter()
                .map(|r| {
                    self.states
                        .get(r.arena)
                        .cloned()
                        .unwrap_or_else(|| RecurrentState::zeros(&self.config))
                })
                .collect();
            match net.act(&graphs, &mut states) {
                Ok(q) => {
                    for (r, s) in ready.iter().zip(states) {
                        if let Some(slot) = self.states.get_mut(r.arena) {
                            *slot = s;
                        }
                    }
                    Some(q)
                }
                Err(error) => {
                    tracing::warn!(%error, "Q-network refused the batch; acting at random");
                    None
                }
            }
        });
        let (epsilon, slot_fraction) = (self.epsilon, self.slot_fraction);
        let demonstrations = self.demonstrations;
        ready
            .iter()
            .enumerate()
            .map(|(i, r)| {
                if demonstrations.demonstrates(r.arena, r.episode, r.decision_step) {
                    return SlotHeuristic.act(&r.input);
                }
                let Some(rng) = self.explore.get_mut(r.arena) else {
                    return Action::STAY;
                };
                if demonstrations.includes(r.arena, r.episode) {
                    // The demonstrator's noise.
                    return Action::from_index(rng.random_range(0..ACTIONS))
                        .unwrap_or(Action::STAY);
                }
                let explore = rng.random::<f64>() < epsilon;
                match (&greedy, explore) {
                    (Some(q), false) => swarmbridge_qnet::greedy(&q[i]),
                    _ if slot_fraction > 0.0 && rng.random::<f64>() < slot_fraction => {
                        SlotHeuristic.act(&r.input)
                    }
                    _ => Action::from_index(rng.random_range(0..ACTIONS)).unwrap_or(Action::STAY),
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmbridge_experiment::Experiment;

    /// Every shipped checkpoint (`data/checkpoints/NAME`, evaluated by the main job and
    /// `swarmbridge compare NAME`) loads into the network its experiment `NAME` describes: a
    /// change of the observation or the network that would break one fails here, not in a demo.
    #[test]
    fn the_shipped_checkpoints_fit_their_experiments() {
        let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data");
        let mut names: Vec<String> = std::fs::read_dir(data.join("checkpoints"))
            .unwrap()
            .map(|entry| entry.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert!(names.contains(&"approach-a".to_owned()), "{names:?}");
        for name in &names {
            let experiment = Experiment::load(&data.join(format!("experiments/{name}.toml")))
                .unwrap_or_else(|e| panic!("{e}"));
            let layout = ObservationLayout::new(&experiment.task);
            let policy = LearnedPolicy::from_checkpoint(
                &layout,
                2,
                0,
                0,
                &data.join("checkpoints").join(name),
                0.0,
            );
            assert!(policy.is_ok(), "{name}: {:?}", policy.err());
        }
    }

    /// Exploring with the slot heuristic takes its action in the given share of the exploring
    /// decisions (without weights every decision explores), and a demonstration episode takes
    /// it at every decision.
    #[test]
    fn slot_guided_exploration_and_demonstrations_follow_the_heuristic() {
        let experiment = Experiment::default();
        let layout = ObservationLayout::new(&experiment.task);
        let observation = layout.empty();
        let input = DecisionInput {
            agent: 1,
            agents: 3,
            setpoint: nalgebra::Vector2::new(0.1, 0.9),
            action_delta: 0.06,
            targets: [
                nalgebra::Vector2::new(0.2, 0.2),
                nalgebra::Vector2::new(0.8, 0.3),
            ],
            observation: &observation,
        };
        let slot = SlotHeuristic.act(&input);
        let ready: Vec<Ready<'_>> = (0..400)
            .map(|arena| Ready {
                arena,
                episode: 3 * arena as u32,
                decision_step: 1,
                input,
            })
            .collect();
        let share = |fraction: f64| {
            let mut policy =
                LearnedPolicy::for_training(&layout, 400, 7, 1).exploring_with_slot(fraction);
            let actions = policy.act(&ready);
            actions.iter().filter(|&&a| a == slot).count() as f64 / actions.len() as f64
        };
        assert_eq!(share(1.0), 1.0);
        // Uniform alone picks it 1 time in 9; half guided, 1/2 + 1/18.
        assert!((share(0.0) - 1.0 / 9.0).abs() < 0.05, "{}", share(0.0));
        assert!(
            (share(0.5) - (0.5 + 0.5 / 9.0)).abs() < 0.08,
            "{}",
            share(0.5)
        );

        let demonstrations = Demonstrations {
            share: 0.5,
            noise: 0.0,
            seed: 11,
        };
        let mut policy = AgentPolicy::Learned(Box::new(
            LearnedPolicy::for_training(&layout, 400, 7, 1).demonstrating(demonstrations),
        ));
        let actions = policy.act(&ready);
        let demonstrated: Vec<bool> = ready.iter().map(|r| policy.demonstrates(r)).collect();
        let count = demonstrated.iter().filter(|&&d| d).count();
        assert!((150..250).contains(&count), "{count} of 400 demonstrated");
        for (action, d) in actions.iter().zip(&demonstrated) {
            assert!(!d || *action == slot, "a demonstration flies the heuristic");
        }
        assert!(
            !AgentPolicy::Slot.demonstrates(&ready[0]),
            "only a learning policy demonstrates"
        );
    }
}
