//! The network's two hot paths: the agent's per-step inference (`act`) and one learner step.
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarmbridge_qnet::{
    ACTIONS, DqnParams, GraphBatch, Mixer, MixerConfig, QNet, QNetConfig, RecurrentState,
    SequenceBatch, Trainer,
};
use swarmbridge_task::{
    Action, LocalGraph, NeighbourView, ObservationInput, ObservationLayout, TaskConfig,
};

/// N = 3, edge filter feature: K = 5, 11 node features, 4 edge features.
fn layout() -> ObservationLayout {
    ObservationLayout::new(&TaskConfig::default())
}

fn graph(r: &mut ChaCha8Rng, layout: &ObservationLayout) -> LocalGraph {
    let mut p = |c: f64| [c + r.random_range(-0.1..0.1), c + r.random_range(-0.1..0.1)];
    let neighbours: Vec<NeighbourView> = [1, 2]
        .into_iter()
        .map(|id| NeighbourView {
            id,
            position: p(0.5).into(),
            last_action: Action::STAY,
            blocked_me: false,
            triggered: false,
        })
        .collect();
    let input = ObservationInput {
        agent: 0,
        position: p(0.5).into(),
        last_action: Action::STAY,
        triggered: false,
        neighbours: &neighbours,
        targets: [p(0.45).into(), p(0.6).into()],
    };
    layout.build(&input).unwrap()
}

fn act(c: &mut Criterion) {
    tch::set_num_threads(1);
    let layout = layout();
    let config = QNetConfig::for_layout(&layout);
    let net = QNet::new(config.clone(), 1);
    let mut r = ChaCha8Rng::seed_from_u64(1);
    let mut group = c.benchmark_group("act");
    for arenas in [1, 16, 64] {
        let graphs: Vec<LocalGraph> = (0..arenas).map(|_| graph(&mut r, &layout)).collect();
        let refs: Vec<&LocalGraph> = graphs.iter().collect();
        let mut states = vec![RecurrentState::zeros(&config); arenas];
        group.bench_with_input(BenchmarkId::from_parameter(arenas), &refs, |b, refs| {
            b.iter(|| black_box(net.act(refs, &mut states).unwrap()));
        });
    }
    group.finish();
}

/// DESIGN §7's starting batch and window, the smaller ones the experiment files use on CPU, and
/// those of approach-a-vdn and approach-a-qmix (6 samples of 3 agents, mixed by their mean or by
/// QMIX's mixer of width 32).
fn train_step(c: &mut Criterion) {
    for (b, burn_in, train, n, group, mixer) in [
        (32, 8, 16, 4, 1, false),
        (16, 4, 8, 4, 1, false),
        (18, 4, 8, 4, 3, false),
        (18, 4, 8, 4, 3, true),
    ] {
        train_step_of(c, (b, burn_in, train, n), group, mixer);
    }
}

fn train_step_of(
    c: &mut Criterion,
    (b, burn_in, train, n): (usize, usize, usize, usize),
    group: usize,
    mixer: bool,
) {
    tch::set_num_threads(1);
    let layout = layout();
    let config = QNetConfig::for_layout(&layout);
    let t = burn_in + train + n;
    let mut r = ChaCha8Rng::seed_from_u64(2);
    let graphs: Vec<LocalGraph> = (0..b * t).map(|_| graph(&mut r, &layout)).collect();
    let refs: Vec<&LocalGraph> = graphs.iter().collect();
    let actions: Vec<i64> = (0..b * t)
        .map(|_| r.random_range(0..ACTIONS as i64))
        .collect();
    let rewards: Vec<f32> = (0..b * t).map(|_| r.random_range(0.0..1.0)).collect();
    let done: Vec<bool> = (0..b * t).map(|i| i % t == t - 3).collect();
    let valid: Vec<bool> = (0..b * t).map(|i| i % t < t - 2).collect();
    let batch = SequenceBatch::from_slices(
        GraphBatch::from_graphs(&config, b, t, &refs).unwrap(),
        &actions,
        &rewards,
        &done,
        &valid,
        burn_in,
        train,
    )
    .unwrap();
    let params = DqnParams {
        gamma: 0.99,
        n_step: n,
        huber_delta: 1.0,
        group,
        negative_td_weight: 1.0,
        ..DqnParams::default()
    };
    let state_features = group * config.node_features;
    let mut trainer = Trainer::new(config, 3, 1e-4);
    let mut name = format!("train_step B{b} T{t} ({burn_in}+{train}+{n})");
    if mixer {
        let mixer = Mixer::try_new(
            MixerConfig {
                agents: group,
                state_features,
                embed: 32,
            },
            4,
        )
        .unwrap();
        let target = mixer.try_clone().unwrap();
        trainer = trainer.with_mixer(mixer, target, 1e-4).unwrap();
        name.push_str(&format!(" qmix of {group}"));
    } else if group > 1 {
        name.push_str(&format!(" vdn of {group}"));
    }
    c.bench_function(&name, |bench| {
        bench.iter(|| black_box(trainer.train_step(&batch, &params).unwrap()));
    });
}

criterion_group!(benches, act, train_step);
criterion_main!(benches);
