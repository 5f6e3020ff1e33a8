//! The trainer learns a small task: the rewarded action depends on a node feature.
#![allow(clippy::unwrap_used)]

mod common;

use common::{config, rng};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use swarmbridge_qnet::{ACTIONS, DqnParams, GraphBatch, QNetConfig, SequenceBatch, Trainer};

/// Steps per synthetic episode.
const EPISODE: usize = 4;
/// Node feature 0 of node 0 tells the steps left, feature 1 which action pays.
const STEPS_LEFT: usize = 0;
const CUE: usize = 1;

fn rewarded(cue: f32) -> i64 {
    if cue > 0.5 { 2 } else { 6 }
}

/// One step's observation: random features on a random number of real slots, with the steps
/// left and the cue on node 0.
fn observation(
    config: &QNetConfig,
    r: &mut ChaCha8Rng,
    steps_left: usize,
    nodes: &mut Vec<f32>,
    edges: &mut Vec<f32>,
    mask: &mut Vec<bool>,
) -> f32 {
    let real = r.random_range(1..=config.max_nodes);
    let cue = if r.random_bool(0.5) { 0.9 } else { 0.1 };
    for slot in 0..config.max_nodes {
        let on = slot < real;
        for _ in 0..config.node_features {
            nodes.push(if on { r.random_range(0.0..1.0) } else { 0.0 });
        }
        for _ in 0..config.edge_features {
            edges.push(if on { r.random_range(-0.2..0.2) } else { 0.0 });
        }
        mask.push(on);
        if slot == 0 {
            let at = nodes.len() - config.node_features;
            nodes[at + STEPS_LEFT] = steps_left as f32 / EPISODE as f32;
            nodes[at + CUE] = cue;
        }
    }
    cue
}

/// Who acts in the sampled episodes.
#[derive(Clone, Copy, PartialEq)]
enum Actor {
    /// Uniformly at random, rewarded 1 for the cue's action.
    Random,
    /// A demonstrator that always takes the cue's action, in episodes that pay nothing: only a
    /// loss that uses the demonstration itself can learn from them.
    Demonstrator,
}

/// `b` windows cut from a stream of episodes.
fn sample(
    config: &QNetConfig,
    r: &mut ChaCha8Rng,
    actor: Actor,
    b: usize,
    burn_in: usize,
    train: usize,
    n: usize,
) -> SequenceBatch {
    let t = burn_in + train + n;
    let (mut nodes, mut edges, mut mask) = (Vec::new(), Vec::new(), Vec::new());
    let (mut actions, mut rewards, mut done, mut valid) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..b {
        let mut step = r.random_range(0..EPISODE);
        for _ in 0..t {
            let cue = observation(config, r, EPISODE - step, &mut nodes, &mut edges, &mut mask);
            let action = match actor {
                Actor::Random => r.random_range(0..ACTIONS as i64),
                Actor::Demonstrator => rewarded(cue),
            };
            actions.push(action);
            let paid = actor == Actor::Random && action == rewarded(cue);
            rewards.push(if paid { 1.0 } else { 0.0 });
            done.push(step == EPISODE - 1);
            valid.push(true);
            step = (step + 1) % EPISODE;
        }
    }
    let graphs = GraphBatch::from_slices(config, b, t, &nodes, &edges, &mask).unwrap();
    SequenceBatch::from_slices(graphs, &actions, &rewards, &done, &valid, burn_in, train)
        .and_then(|s| s.with_demonstrated(&vec![actor == Actor::Demonstrator; b * t]))
        .unwrap()
}

/// Of `trials` fresh observations at an episode's first step (zero LSTM state), those where
/// the greedy action is the cue's.
fn greedy_right(trainer: &Trainer, r: &mut ChaCha8Rng, trials: usize) -> usize {
    let config = trainer.online().config().clone();
    (0..trials)
        .filter(|_| {
            let (mut nodes, mut edges, mut mask) = (Vec::new(), Vec::new(), Vec::new());
            let cue = observation(&config, r, EPISODE, &mut nodes, &mut edges, &mut mask);
            let graphs = GraphBatch::from_slices(&config, 1, 1, &nodes, &edges, &mask).unwrap();
            let (q, _) = trainer.online().forward(&graphs, None);
            q.view(-1).argmax(0, false).int64_value(&[]) == rewarded(cue)
        })
        .count()
}

#[test]
fn trainer_learns_the_rewarded_action() {
    tch::set_num_threads(1);
    let config = config();
    let mut trainer = Trainer::new(config.clone(), 1, 1e-3);
    let params = DqnParams {
        gamma: 0.5,
        n_step: 1,
        huber_delta: 1.0,
        group: 1,
        negative_td_weight: 1.0,
        ..DqnParams::default()
    };
    let mut r = rng(1);
    let mut losses = Vec::new();
    for step in 0..300 {
        let batch = sample(&config, &mut r, Actor::Random, 16, 2, 4, params.n_step);
        let stats = trainer.train_step(&batch, &params).unwrap();
        assert!(stats.loss.is_finite() && stats.grad_norm.is_finite());
        losses.push(stats.loss);
        if step % 50 == 49 {
            trainer.sync_target().unwrap();
        }
    }
    assert_eq!(trainer.steps(), 300);
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let (first, last) = (mean(&losses[..20]), mean(&losses[losses.len() - 20..]));
    eprintln!("loss {first:.4} → {last:.4}");
    assert!(last < first / 5.0, "loss {first} → {last}");

    let trials = 200;
    let right = greedy_right(&trainer, &mut r, trials);
    eprintln!("greedy right {right}/{trials}");
    assert!(right >= trials * 95 / 100, "{right}/{trials}");
}

/// Demonstrations that pay nothing teach the TD loss nothing about which action is the
/// demonstrator's; DQfD's large-margin loss makes it the greedy one.
#[test]
fn the_large_margin_loss_makes_the_demonstrated_action_greedy() {
    tch::set_num_threads(1);
    let config = config();
    let right_after = |large_margin_weight: f64| {
        let mut trainer = Trainer::new(config.clone(), 1, 1e-3);
        let params = DqnParams {
            gamma: 0.5,
            n_step: 1,
            large_margin_weight,
            ..DqnParams::default()
        };
        let mut r = rng(3);
        for step in 0..300 {
            let batch = sample(&config, &mut r, Actor::Demonstrator, 16, 2, 4, 1);
            let stats = trainer.train_step(&batch, &params).unwrap();
            assert!(stats.loss.is_finite());
            if step % 50 == 49 {
                trainer.sync_target().unwrap();
            }
        }
        greedy_right(&trainer, &mut r, 200)
    };
    let (without, with) = (right_after(0.0), right_after(1.0));
    eprintln!("greedy right without the margin {without}/200, with {with}/200");
    assert!(with >= 190, "{with}/200 with the margin");
    assert!(
        without < 150,
        "{without}/200 without: the TD loss alone should not tell"
    );
}

#[test]
fn a_trainer_resumes_from_existing_networks() {
    tch::set_num_threads(1);
    let config = config();
    let mut r = rng(2);
    let batch = sample(&config, &mut r, Actor::Random, 4, 1, 2, 1);
    let params = DqnParams {
        gamma: 0.9,
        n_step: 1,
        huber_delta: 1.0,
        group: 1,
        negative_td_weight: 1.0,
        ..DqnParams::default()
    };
    let mut first = Trainer::new(config.clone(), 3, 1e-3);
    first.train_step(&batch, &params).unwrap();
    let online = first.online().try_clone().unwrap();
    let target = first.target().try_clone().unwrap();
    let q = |net: &swarmbridge_qnet::QNet| {
        Vec::<f32>::try_from(net.forward(&batch.graphs, None).0.flatten(0, -1)).unwrap()
    };
    let resumed = Trainer::from_nets(online, target, 1e-3);
    assert_eq!(q(resumed.online()), q(first.online()));
    assert_eq!(q(resumed.target()), q(first.target()));
    assert_ne!(q(resumed.online()), q(resumed.target()));

    let other = swarmbridge_qnet::QNet::new(
        QNetConfig {
            hidden: 32,
            ..config.clone()
        },
        4,
    );
    let same = swarmbridge_qnet::QNet::new(config, 5);
    assert!(Trainer::try_from_nets(same, other, 1e-3).is_err());
}
