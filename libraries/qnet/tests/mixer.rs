//! QMIX's mixer: monotonic in every agent's value, its joint state, its weights, and a trainer
//! that trains and checkpoints it.
#![allow(clippy::unwrap_used)]

mod common;

use common::{batch_of, config, layout, random_graph, rng};
use rand::Rng;
use swarmbridge_qnet::{
    DqnParams, Mixer, MixerConfig, SequenceBatch, Trainer, checkpoint, joint_state,
};
use swarmbridge_task::LocalGraph;
use tch::{Kind, Tensor};

fn mixer_config(agents: usize) -> MixerConfig {
    MixerConfig {
        agents,
        state_features: agents * config().node_features,
        embed: 16,
    }
}

fn uniform(r: &mut impl Rng, shape: &[i64], low: f32, high: f32) -> Tensor {
    let count = shape.iter().product::<i64>() as usize;
    let values: Vec<f32> = (0..count).map(|_| r.random_range(low..high)).collect();
    Tensor::from_slice(&values).view(shape)
}

#[test]
fn the_team_value_never_falls_when_an_agent_value_rises() {
    tch::set_num_threads(1);
    let mut r = rng(1);
    for seed in 0..8 {
        let config = mixer_config(3);
        let mixer = Mixer::try_new(config.clone(), seed).unwrap();
        let s = config.state_features as i64;
        let q = uniform(&mut r, &[4, 5, 3], -10.0, 10.0).set_requires_grad(true);
        let state = uniform(&mut r, &[4, 5, s], -1.0, 1.0);
        let total = mixer.f_forward(&q, &state).unwrap();
        assert_eq!(total.size(), vec![4, 5]);
        total.sum(Kind::Float).backward();
        let slopes = Vec::<f32>::try_from(q.grad().flatten(0, -1)).unwrap();
        assert!(slopes.iter().all(|&d| d >= 0.0), "seed {seed}: {slopes:?}");
        // And the state matters: another state, another team value for the same Q_i.
        let other = uniform(&mut r, &[4, 5, s], -1.0, 1.0);
        let moved = mixer.f_forward(&q.detach(), &other).unwrap();
        assert!(f64::try_from((moved - total.detach()).abs().max()).unwrap() > 1e-4);
    }
}

#[test]
fn inputs_of_another_shape_are_refused() {
    let config = mixer_config(3);
    let mixer = Mixer::try_new(config.clone(), 1).unwrap();
    let s = config.state_features as i64;
    let zeros = |shape: &[i64]| Tensor::zeros(shape, (Kind::Float, tch::Device::Cpu));
    assert!(
        mixer
            .f_forward(&zeros(&[2, 4, 2]), &zeros(&[2, 4, s]))
            .is_err()
    );
    assert!(
        mixer
            .f_forward(&zeros(&[2, 4, 3]), &zeros(&[2, 4, s + 1]))
            .is_err()
    );
    assert!(
        mixer
            .f_forward(&zeros(&[2, 4, 3]), &zeros(&[2, 5, s]))
            .is_err()
    );
    assert!(Mixer::try_new(MixerConfig { embed: 0, ..config }, 1).is_err());
}

#[test]
fn the_joint_state_puts_each_agent_own_node_side_by_side() {
    let layout = layout();
    let mut r = rng(2);
    let (samples, group, time) = (2, 3, 4);
    let graphs: Vec<LocalGraph> = (0..samples * group * time)
        .map(|_| random_graph(&mut r, &layout))
        .collect();
    let batch = batch_of(&config(), samples * group, time, &graphs);
    let state = joint_state(&batch, group).unwrap();
    let f = config().node_features;
    assert_eq!(
        state.size(),
        vec![samples as i64, time as i64, (group * f) as i64]
    );
    for sample in 0..samples {
        for t in 0..time {
            let row = Vec::<f32>::try_from(state.get(sample as i64).get(t as i64)).unwrap();
            for agent in 0..group {
                let own = &graphs[(sample * group + agent) * time + t].nodes()[..f];
                assert_eq!(&row[agent * f..(agent + 1) * f], own);
            }
        }
    }
    assert!(
        joint_state(&batch, 4).is_err(),
        "6 windows are not groups of 4"
    );
}

#[test]
fn mixer_weights_round_trip_and_refuse_another_mixer() {
    let mut a = Mixer::try_new(mixer_config(3), 1).unwrap();
    let b = Mixer::try_new(mixer_config(3), 2).unwrap();
    let s = mixer_config(3).state_features as i64;
    let mut r = rng(3);
    let (q, state) = (
        uniform(&mut r, &[1, 2, 3], -1.0, 1.0),
        uniform(&mut r, &[1, 2, s], -1.0, 1.0),
    );
    let out = |m: &Mixer| Vec::<f32>::try_from(m.f_forward(&q, &state).unwrap().view(-1)).unwrap();
    assert_ne!(out(&a), out(&b));
    a.load_bytes(&b.to_bytes().unwrap()).unwrap();
    assert_eq!(out(&a), out(&b));
    let mut two = Mixer::try_new(mixer_config(2), 1).unwrap();
    assert!(two.load_bytes(&b.to_bytes().unwrap()).is_err());
    assert!(two.copy_from(&b).is_err());
}

/// Random windows of 2 samples × 3 agents sharing one episode that runs throughout.
fn joint_batch(seed: u64) -> SequenceBatch {
    let (burn_in, train, n) = (1, 3, 1);
    let (windows, t) = (6, burn_in + train + n);
    let mut r = rng(seed);
    let graphs: Vec<LocalGraph> = (0..windows * t)
        .map(|_| random_graph(&mut r, &layout()))
        .collect();
    let actions: Vec<i64> = (0..windows * t).map(|_| r.random_range(0..9)).collect();
    let rewards: Vec<f32> = (0..windows * t).map(|_| r.random_range(0.0..1.0)).collect();
    SequenceBatch::from_slices(
        batch_of(&config(), windows, t, &graphs),
        &actions,
        &rewards,
        &vec![false; windows * t],
        &vec![true; windows * t],
        burn_in,
        train,
    )
    .unwrap()
}

#[test]
fn a_trainer_with_a_mixer_trains_it_syncs_it_and_checkpoints_it() {
    tch::set_num_threads(1);
    let mixer = Mixer::try_new(mixer_config(3), 4).unwrap();
    let target = mixer.try_clone().unwrap();
    let mut trainer = Trainer::try_new(config(), 5, 1e-3)
        .unwrap()
        .with_mixer(mixer, target, 1e-3)
        .unwrap();
    let params = DqnParams {
        gamma: 0.9,
        n_step: 1,
        huber_delta: 1.0,
        group: 3,
        negative_td_weight: 1.0,
        ..DqnParams::default()
    };
    let batch = joint_batch(6);
    // What a mixer makes of fixed values and states (weight archives are not byte-stable).
    let s = mixer_config(3).state_features as i64;
    let mut r = rng(7);
    let (q, state) = (
        uniform(&mut r, &[2, 3, 3], -1.0, 1.0),
        uniform(&mut r, &[2, 3, s], -1.0, 1.0),
    );
    let out = |m: &Mixer| Vec::<f32>::try_from(m.f_forward(&q, &state).unwrap().view(-1)).unwrap();
    let outputs = |t: &Trainer| {
        let (m, tm) = t.mixer().unwrap();
        (out(m), out(tm))
    };
    let before = outputs(&trainer);
    let first = trainer.train_step(&batch, &params).unwrap();
    for _ in 0..30 {
        trainer.train_step(&batch, &params).unwrap();
    }
    let last = trainer.train_step(&batch, &params).unwrap();
    assert!(last.loss < first.loss, "{} → {}", first.loss, last.loss);
    let trained = outputs(&trainer);
    assert!(trained.0 != before.0, "the mixer was trained");
    assert!(trained.1 == before.1, "its target was not");
    trainer.sync_target().unwrap();
    let synced = outputs(&trainer);
    assert!(synced.0 == synced.1, "the sync copies the mixer");
    assert!(synced.0 == trained.0);

    let dir = std::env::temp_dir().join(format!("sb-mixer-checkpoint-{}", std::process::id()));
    let state = checkpoint::CheckpointState {
        format: checkpoint::FORMAT,
        experiment: "qmix".into(),
        qnet: config(),
        gradient_steps: trainer.steps(),
        env_steps: 0,
        weights_version: 0,
        episodes: 0,
        transitions_received: 0,
        wall_clock_s: 0.0,
        mixer: None,
        sessions: 1,
    };
    checkpoint::save(&dir, &trainer, &state).unwrap();
    assert_eq!(
        checkpoint::load_state(&dir).unwrap().mixer,
        Some(mixer_config(3)),
        "the state names the trainer's mixer"
    );
    let (mixer, target) = checkpoint::load_mixers(&dir).unwrap().unwrap();
    assert!(
        (out(&mixer), out(&target)) == synced,
        "the checkpoint round-trips both"
    );

    // A trainer without a mixer leaves a checkpoint without one.
    let plain = Trainer::try_new(config(), 5, 1e-3).unwrap();
    checkpoint::save(&dir, &plain, &state).unwrap();
    assert!(checkpoint::load_mixers(&dir).unwrap().is_none());
    assert!(!dir.join(checkpoint::MIXER).exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
