//! The double-DQN loss against a naive per-element implementation.
#![allow(clippy::unwrap_used)]

mod common;

use common::{batch_of, config, layout, random_graph, rng, values};
use rand::Rng;
use swarmbridge_qnet::{
    ACTIONS, DqnParams, Mixer, MixerConfig, QNet, QNetError, SequenceBatch, double_dqn_loss,
    qmix_loss,
};
use swarmbridge_task::LocalGraph;
use tch::Tensor;

/// Per-sequence episode structure of the test windows.
struct Windows {
    b: usize,
    t: usize,
    actions: Vec<i64>,
    rewards: Vec<f32>,
    done: Vec<bool>,
    valid: Vec<bool>,
}

/// Four sequences: one episode throughout; a done mid-window and a new episode after it; a done
/// then padding; padding with no done before it (an episode cut by its time limit).
fn windows(t: usize, seed: u64) -> Windows {
    let b = 4;
    let mut r = rng(seed);
    let mut w = Windows {
        b,
        t,
        actions: (0..b * t)
            .map(|_| r.random_range(0..ACTIONS as i64))
            .collect(),
        rewards: (0..b * t).map(|_| r.random_range(-2.0..2.0)).collect(),
        done: vec![false; b * t],
        valid: vec![true; b * t],
    };
    w.done[t + 4] = true;
    w.done[2 * t + 5] = true;
    for s in 6..t {
        w.valid[2 * t + s] = false;
    }
    for s in t - 3..t {
        w.valid[3 * t + s] = false;
    }
    w
}

/// Two samples of two agents: each pair shares its episode structure (the first runs
/// throughout, the second ends mid-window), not its observations, actions or rewards.
fn paired_windows(t: usize, seed: u64) -> Windows {
    let mut w = windows(t, seed);
    for s in 0..t {
        w.done[s] = false;
        w.valid[s] = true;
        w.done[t + s] = false;
        w.valid[t + s] = true;
        w.done[2 * t + s] = s == 5;
        w.valid[2 * t + s] = s <= 5;
        w.done[3 * t + s] = s == 5;
        w.valid[3 * t + s] = s <= 5;
    }
    w
}

/// Two samples of two agents ([`paired_windows`]), random observations, two networks and the
/// loss's parameters for groups of two, all from `seed`.
struct Paired {
    burn_in: usize,
    train: usize,
    n: usize,
    t: usize,
    graphs: Vec<LocalGraph>,
    w: Windows,
    online: QNet,
    target: QNet,
    p: DqnParams,
    batch: SequenceBatch,
}

fn paired(seed: u64) -> Paired {
    let (burn_in, train, n) = (2, 6, 3);
    let t = burn_in + train + n;
    let graphs = graphs(4 * t, seed);
    let w = paired_windows(t, seed);
    let batch = sequence_batch(&w, &graphs, burn_in, train);
    Paired {
        burn_in,
        train,
        n,
        t,
        online: QNet::new(config(), 1 + seed as i64),
        target: QNet::new(config(), 2 + seed as i64),
        p: DqnParams {
            gamma: 0.9,
            n_step: n,
            huber_delta: 0.3,
            group: 2,
            negative_td_weight: 1.0,
            ..DqnParams::default()
        },
        graphs,
        w,
        batch,
    }
}

fn sequence_batch(
    w: &Windows,
    graphs: &[LocalGraph],
    burn_in: usize,
    train: usize,
) -> SequenceBatch {
    let config = config();
    SequenceBatch::from_slices(
        batch_of(&config, w.b, w.t, graphs),
        &w.actions,
        &w.rewards,
        &w.done,
        &w.valid,
        burn_in,
        train,
    )
    .unwrap()
}

/// `count` random observations of the test layout.
fn graphs(count: usize, seed: u64) -> Vec<LocalGraph> {
    let layout = layout();
    let mut r = rng(seed);
    (0..count).map(|_| random_graph(&mut r, &layout)).collect()
}

fn argmax(q: &[f32]) -> usize {
    (0..q.len()).max_by(|&i, &j| q[i].total_cmp(&q[j])).unwrap()
}

/// The loss and mean |TD error| equal the hand-written ones to float error.
fn assert_close((loss, td): (f64, f64), (want_loss, want_td): (f64, f64)) {
    assert!(
        (loss - want_loss).abs() < 1e-5 * want_loss.max(1.0),
        "loss {loss} vs {want_loss}"
    );
    assert!(
        (td - want_td).abs() < 1e-5 * want_td.max(1.0),
        "td {td} vs {want_td}"
    );
}

fn huber(x: f64, delta: f64) -> f64 {
    if x.abs() <= delta {
        0.5 * x * x
    } else {
        delta * (x.abs() - 0.5 * delta)
    }
}

/// The loss by hand: per sequence and step, loops over the Q-values of whole-sequence forwards.
fn naive(
    online: &QNet,
    target: &QNet,
    w: &Windows,
    graphs: &[LocalGraph],
    burn_in: usize,
    train: usize,
    p: &DqnParams,
) -> (f64, f64) {
    let terms = naive_terms(online, target, w, graphs, burn_in, train, p);
    let (mut loss, mut td) = (0.0, 0.0);
    for term in &terms {
        let (taken, g) = (term.taken, term.target(p));
        let weight = if g < taken { p.negative_td_weight } else { 1.0 };
        loss += weight * huber(taken - g, p.huber_delta);
        td += (taken - g).abs();
    }
    let count = terms.len() as f64;
    (loss / count, td / count)
}

/// One covered step, by hand.
struct Term {
    /// Sequence.
    b: usize,
    /// Step in it.
    t: usize,
    /// `Q(s_t, a_t)`.
    taken: f64,
    /// `Σ_{k<n} γ^k r_{t+k}`, up to a done.
    ret: f64,
    /// `Q_target(s_{t+n}, argmax Q_online(s_{t+n}))`, unless the return ended at a done.
    bootstrap: Option<f64>,
}

impl Term {
    /// `G`: the return and the discounted bootstrap.
    fn target(&self, p: &DqnParams) -> f64 {
        self.ret
            + self
                .bootstrap
                .map_or(0.0, |q| p.gamma.powi(p.n_step as i32) * q)
    }
}

/// Every covered step, by hand.
fn naive_terms(
    online: &QNet,
    target: &QNet,
    w: &Windows,
    graphs: &[LocalGraph],
    burn_in: usize,
    train: usize,
    p: &DqnParams,
) -> Vec<Term> {
    let config = config();
    let batch = batch_of(&config, w.b, w.t, graphs);
    let q_on = values(&online.forward(&batch, None).0);
    let q_tg = values(&target.forward(&batch, None).0);
    let q = |all: &[f32], b: usize, s: usize| all[(b * w.t + s) * ACTIONS..][..ACTIONS].to_vec();
    let mut terms = Vec::new();
    for b in 0..w.b {
        for t in burn_in..burn_in + train {
            let at = |s: usize| b * w.t + s;
            if !w.valid[at(t)] {
                continue;
            }
            let mut g = 0.0;
            let mut discount = 1.0;
            let mut ended = false;
            let mut cut = false;
            for k in 0..p.n_step {
                let s = t + k;
                if !w.valid[at(s)] {
                    cut = true;
                    break;
                }
                g += discount * f64::from(w.rewards[at(s)]);
                discount *= p.gamma;
                if w.done[at(s)] {
                    ended = true;
                    break;
                }
            }
            let next = t + p.n_step;
            if !ended && (cut || !w.valid[at(next)]) {
                // Cut short (a time limit), not ended: no target, no loss.
                continue;
            }
            let bootstrap = (!ended).then(|| {
                let best = argmax(&q(&q_on, b, next));
                f64::from(q(&q_tg, b, next)[best])
            });
            let taken = f64::from(q(&q_on, b, t)[w.actions[at(t)] as usize]);
            terms.push(Term {
                b,
                t,
                taken,
                ret: g,
                bootstrap,
            });
        }
    }
    terms
}

fn check(n_step: usize, burn_in: usize, train: usize, huber_delta: f64, seed: u64) {
    check_weighted(n_step, burn_in, train, huber_delta, 1.0, seed);
}

fn check_weighted(
    n_step: usize,
    burn_in: usize,
    train: usize,
    huber_delta: f64,
    negative_td_weight: f64,
    seed: u64,
) {
    let t = burn_in + train + n_step;
    let graphs = graphs(4 * t, seed);
    let w = windows(t, seed);
    let online = QNet::new(config(), 1 + seed as i64);
    let target = QNet::new(config(), 100 + seed as i64);
    let p = DqnParams {
        gamma: 0.9,
        n_step,
        huber_delta,
        group: 1,
        negative_td_weight,
        ..DqnParams::default()
    };
    let batch = sequence_batch(&w, &graphs, burn_in, train);
    let (loss, td) = double_dqn_loss(&online, &target, &batch, &p).unwrap();
    assert!(loss.requires_grad());
    let loss = f64::try_from(&loss).unwrap();
    let (want_loss, want_td) = naive(&online, &target, &w, &graphs, burn_in, train, &p);
    assert_close((loss, td), (want_loss, want_td));
}

#[test]
fn one_step_matches_the_naive_loss() {
    tch::set_num_threads(1);
    check(1, 2, 6, 1.0, 1);
}

#[test]
fn four_steps_match_the_naive_loss() {
    tch::set_num_threads(1);
    check(4, 2, 6, 1.0, 2);
    // Without burn-in, and with a Huber delta small enough to make every error linear.
    check(4, 0, 7, 0.05, 3);
}

#[test]
fn hysteretic_learners_weight_the_steps_whose_target_is_below_their_value() {
    tch::set_num_threads(1);
    check_weighted(4, 2, 6, 1.0, 0.2, 5);
    check_weighted(1, 0, 8, 0.05, 0.5, 6);
}

/// DQfD's large-margin term adds λ times the mean, over the valid trained steps marked as
/// demonstrated, of `max_a [Q(s, a) + m · (a ≠ a_E)] − Q(s, a_E)`; unmarked steps add nothing.
#[test]
fn the_large_margin_term_ranks_the_demonstrated_action_by_hand() {
    let (burn_in, train, n, seed) = (2, 6, 3, 21);
    let t = burn_in + train + n;
    let graphs = graphs(4 * t, seed);
    let w = windows(t, seed);
    let online = QNet::new(config(), 5);
    let target = QNet::new(config(), 6);
    let mut r = rng(seed + 1);
    let marked: Vec<bool> = (0..w.b * w.t).map(|_| r.random_bool(0.5)).collect();
    let plain = sequence_batch(&w, &graphs, burn_in, train);
    let demonstrated = sequence_batch(&w, &graphs, burn_in, train)
        .with_demonstrated(&marked)
        .unwrap();
    let loss = |batch: &SequenceBatch, large_margin_weight: f64| {
        let p = DqnParams {
            gamma: 0.9,
            n_step: n,
            large_margin_weight,
            large_margin: 0.8,
            ..DqnParams::default()
        };
        f64::try_from(double_dqn_loss(&online, &target, batch, &p).unwrap().0).unwrap()
    };

    let q_on = values(
        &online
            .forward(&batch_of(&config(), w.b, w.t, &graphs), None)
            .0,
    );
    let (mut sum, mut count) = (0.0, 0);
    for b in 0..w.b {
        for step in burn_in..burn_in + train {
            let at = b * w.t + step;
            if !(w.valid[at] && marked[at]) {
                continue;
            }
            let q = &q_on[at * ACTIONS..][..ACTIONS];
            let expert = w.actions[at] as usize;
            let best = (0..ACTIONS)
                .map(|a| f64::from(q[a]) + if a == expert { 0.0 } else { 0.8 })
                .fold(f64::NEG_INFINITY, f64::max);
            sum += best - f64::from(q[expert]);
            count += 1;
        }
    }
    assert!(count > 0, "some trained step is marked");
    let want = 2.5 * sum / f64::from(count);
    let got = loss(&demonstrated, 2.5) - loss(&demonstrated, 0.0);
    assert!((got - want).abs() < 1e-5 * want.max(1.0), "{got} vs {want}");
    assert!(
        (loss(&plain, 2.5) - loss(&plain, 0.0)).abs() < 1e-9,
        "no demonstrated step, no term"
    );
    assert!(
        sequence_batch(&w, &graphs, burn_in, train)
            .with_demonstrated(&marked[1..])
            .is_err(),
        "a mark per step"
    );
}

/// The self-imitation term adds λ times the mean, over the valid trained steps, of the Huber loss
/// between `Q(s, a)` and `max(R, Q(s, a))`: a step whose value is already above its return adds
/// nothing, so returns below every value add no term at all.
#[test]
fn the_self_imitation_term_raises_values_below_their_returns_by_hand() {
    let (burn_in, train, n, seed, delta) = (2, 6, 3, 23, 0.5);
    let t = burn_in + train + n;
    let graphs = graphs(4 * t, seed);
    let w = windows(t, seed);
    let online = QNet::new(config(), 7);
    let target = QNet::new(config(), 8);
    let q_on = values(
        &online
            .forward(&batch_of(&config(), w.b, w.t, &graphs), None)
            .0,
    );
    let taken = |at: usize| f64::from(q_on[at * ACTIONS + w.actions[at] as usize]);
    // Returns on either side of the values, by a margin beyond float error.
    let mut r = rng(seed + 2);
    let returns: Vec<f32> = (0..w.b * w.t)
        .map(|at| (taken(at) + r.random_range(-1.5..1.5)) as f32)
        .collect();
    let loss = |returns: &[f32], self_imitation_weight: f64| {
        let p = DqnParams {
            gamma: 0.9,
            n_step: n,
            huber_delta: delta,
            self_imitation_weight,
            ..DqnParams::default()
        };
        let batch = sequence_batch(&w, &graphs, burn_in, train)
            .with_returns(returns)
            .unwrap();
        f64::try_from(double_dqn_loss(&online, &target, &batch, &p).unwrap().0).unwrap()
    };
    let huber = |x: f64| {
        if x.abs() <= delta {
            0.5 * x * x
        } else {
            delta * (x.abs() - 0.5 * delta)
        }
    };
    let (mut sum, mut count, mut below) = (0.0, 0, 0);
    for b in 0..w.b {
        for step in burn_in..burn_in + train {
            let at = b * w.t + step;
            if !w.valid[at] {
                continue;
            }
            let gap = f64::from(returns[at]) - taken(at);
            if gap > 0.0 {
                sum += huber(gap);
                below += 1;
            }
            count += 1;
        }
    }
    assert!(
        below > 0 && below < count,
        "values on both sides of their returns"
    );
    let want = 1.5 * sum / f64::from(count);
    let got = loss(&returns, 1.5) - loss(&returns, 0.0);
    assert!((got - want).abs() < 1e-5 * want.max(1.0), "{got} vs {want}");
    let low: Vec<f32> = (0..w.b * w.t).map(|at| (taken(at) - 1.0) as f32).collect();
    assert!(
        (loss(&low, 1.5) - loss(&low, 0.0)).abs() < 1e-9,
        "values above their returns are left alone"
    );
    assert!(
        sequence_batch(&w, &graphs, burn_in, train)
            .with_returns(&returns[1..])
            .is_err(),
        "a return per step"
    );
}

#[test]
fn a_group_fits_the_mean_of_its_values_to_the_mean_of_its_targets() {
    tch::set_num_threads(1);
    let Paired {
        burn_in,
        train,
        graphs,
        w,
        online,
        target,
        p,
        batch,
        ..
    } = paired(7);
    let (loss, td) = double_dqn_loss(&online, &target, &batch, &p).unwrap();
    let loss = f64::try_from(&loss).unwrap();
    let terms = naive_terms(&online, &target, &w, &graphs, burn_in, train, &p);
    let mut mixed = std::collections::BTreeMap::<(usize, usize), (f64, f64, u32)>::new();
    for term in terms {
        let m = mixed.entry((term.b / 2, term.t)).or_default();
        *m = (m.0 + term.taken / 2.0, m.1 + term.target(&p) / 2.0, m.2 + 1);
    }
    assert!(
        mixed.values().all(|m| m.2 == 2),
        "both agents cover each step"
    );
    let count = mixed.len() as f64;
    let want_loss = mixed
        .values()
        .map(|m| huber(m.0 - m.1, p.huber_delta))
        .sum::<f64>()
        / count;
    let want_td = mixed.values().map(|m| (m.0 - m.1).abs()).sum::<f64>() / count;
    assert_close((loss, td), (want_loss, want_td));
    // It is not the independent loss.
    let alone = double_dqn_loss(&online, &target, &batch, &DqnParams { group: 1, ..p }).unwrap();
    assert!((f64::try_from(&alone.0).unwrap() - loss).abs() > 1e-4);
    // A batch that is not whole groups is refused.
    let p3 = DqnParams { group: 3, ..p };
    assert!(double_dqn_loss(&online, &target, &batch, &p3).is_err());
}

#[test]
fn qmix_fits_the_mixed_values_to_the_mixed_bootstrap_of_the_target_mixer() {
    tch::set_num_threads(1);
    let Paired {
        burn_in,
        train,
        n,
        t,
        graphs,
        w,
        online,
        target,
        p,
        batch,
    } = paired(11);
    let features = config().node_features;
    let mixer_config = MixerConfig {
        agents: 2,
        state_features: 2 * features,
        embed: 8,
    };
    let mixer = Mixer::try_new(mixer_config.clone(), 14).unwrap();
    let target_mixer = Mixer::try_new(mixer_config, 15).unwrap();
    let (loss, td) = qmix_loss(&online, &target, (&mixer, &target_mixer), &batch, &p).unwrap();
    assert!(loss.requires_grad());
    let loss = f64::try_from(&loss).unwrap();

    // By hand: each (sample, step) mixes its two agents' terms, in the joint state of that step
    // (both agents' own nodes side by side, the lower id first).
    let state = |sample: usize, step: usize| {
        let own = |b: usize| graphs[b * t + step].nodes()[..features].to_vec();
        let joint = [own(2 * sample), own(2 * sample + 1)].concat();
        Tensor::from_slice(&joint).view([1, 1, 2 * features as i64])
    };
    let mix = |m: &Mixer, q: [f64; 2], s: Tensor| {
        let q = Tensor::from_slice(&[q[0] as f32, q[1] as f32]).view([1, 1, 2]);
        f64::try_from(m.f_forward(&q, &s).unwrap().view(-1)).unwrap()
    };
    let terms = naive_terms(&online, &target, &w, &graphs, burn_in, train, &p);
    let mut by_step = std::collections::BTreeMap::<(usize, usize), Vec<Term>>::new();
    for term in terms {
        by_step.entry((term.b / 2, term.t)).or_default().push(term);
    }
    let (mut want_loss, mut want_td) = (0.0, 0.0);
    for (&(sample, step), pair) in &by_step {
        assert_eq!(pair.len(), 2, "both agents cover each step");
        let q_tot = mix(&mixer, [pair[0].taken, pair[1].taken], state(sample, step));
        let ret = (pair[0].ret + pair[1].ret) / 2.0;
        let g = match (pair[0].bootstrap, pair[1].bootstrap) {
            (Some(a), Some(b)) => {
                let next = mix(&target_mixer, [a, b], state(sample, step + n));
                ret + p.gamma.powi(n as i32) * next
            }
            (None, None) => ret,
            _ => panic!("a pair shares its episode's end"),
        };
        want_loss += huber(q_tot - g, p.huber_delta);
        want_td += (q_tot - g).abs();
    }
    let count = by_step.len() as f64;
    let (want_loss, want_td) = (want_loss / count, want_td / count);
    assert_close((loss, td), (want_loss, want_td));
    // Mixers for another group size are refused.
    let p3 = DqnParams { group: 4, ..p };
    assert!(qmix_loss(&online, &target, (&mixer, &target_mixer), &batch, &p3).is_err());
}

#[test]
fn only_the_online_net_gets_gradients() {
    tch::set_num_threads(1);
    let (burn_in, train, n) = (2, 3, 2);
    let t = burn_in + train + n;
    let graphs = graphs(4 * t, 4);
    let w = windows(t, 4);
    let online = QNet::new(config(), 5);
    let target = QNet::new(config(), 6);
    let batch = sequence_batch(&w, &graphs, burn_in, train);
    let p = DqnParams {
        gamma: 0.99,
        n_step: n,
        huber_delta: 1.0,
        group: 1,
        negative_td_weight: 1.0,
        ..DqnParams::default()
    };
    let (loss, _) = double_dqn_loss(&online, &target, &batch, &p).unwrap();
    loss.backward();
    let defined = |net: &QNet| {
        net.var_store()
            .trainable_variables()
            .iter()
            .filter(|v| v.grad().defined())
            .count()
    };
    assert_eq!(
        defined(&online),
        online.var_store().trainable_variables().len()
    );
    assert_eq!(defined(&target), 0);
}

#[test]
fn malformed_batches_are_errors() {
    tch::set_num_threads(1);
    let (burn_in, train) = (1, 2);
    let t = burn_in + train + 2;
    let graphs = graphs(4 * t, 7);
    let mut w = windows(t, 7);
    let net = QNet::new(config(), 8);
    let p = |n_step| DqnParams {
        gamma: 0.99,
        n_step,
        huber_delta: 1.0,
        group: 1,
        negative_td_weight: 1.0,
        ..DqnParams::default()
    };
    let batch = sequence_batch(&w, &graphs, burn_in, train);
    assert!(double_dqn_loss(&net, &net, &batch, &p(2)).is_ok());
    // The window must be exactly burn_in + train_steps + n_step.
    assert!(matches!(
        double_dqn_loss(&net, &net, &batch, &p(3)),
        Err(QNetError::Shape { .. })
    ));
    assert!(double_dqn_loss(&net, &net, &batch, &p(0)).is_err());
    let bad_gamma = DqnParams { gamma: 1.5, ..p(2) };
    assert!(double_dqn_loss(&net, &net, &batch, &bad_gamma).is_err());
    // An action index out of range.
    w.actions[3] = ACTIONS as i64;
    let batch = sequence_batch(&w, &graphs, burn_in, train);
    assert!(matches!(
        double_dqn_loss(&net, &net, &batch, &p(2)),
        Err(QNetError::Invalid(_))
    ));
    // Tensors of the wrong shape or kind.
    w.actions[3] = 0;
    let mut batch = sequence_batch(&w, &graphs, burn_in, train);
    batch.actions = batch.actions.to_kind(tch::Kind::Float);
    assert!(double_dqn_loss(&net, &net, &batch, &p(2)).is_err());
    batch.actions = Tensor::zeros([4, t as i64 - 1], (tch::Kind::Int64, tch::Device::Cpu));
    assert!(double_dqn_loss(&net, &net, &batch, &p(2)).is_err());
    assert!(
        SequenceBatch::from_slices(
            batch_of(&config(), 4, t, &graphs),
            &w.actions[1..],
            &w.rewards,
            &w.done,
            &w.valid,
            burn_in,
            train,
        )
        .is_err()
    );
}

/// A window whose burn-in is all padding (its trained part starts an episode) is trained from the
/// zero state, exactly as the same steps without a burn-in: the padding leaves no trace.
#[test]
fn a_padded_burn_in_starts_from_the_zero_state() {
    tch::set_num_threads(1);
    let (burn_in, train, n_step) = (3, 5, 2);
    let rest = train + n_step;
    let layout = layout();
    let mut r = rng(9);
    let episode: Vec<LocalGraph> = (0..rest).map(|_| random_graph(&mut r, &layout)).collect();
    let w_rest = windows(rest, 9);
    let b = w_rest.b;
    // The same sequences after `burn_in` steps of padding (garbage observations, not valid).
    let mut graphs = Vec::new();
    let mut padded = Windows {
        b,
        t: burn_in + rest,
        actions: Vec::new(),
        rewards: Vec::new(),
        done: Vec::new(),
        valid: Vec::new(),
    };
    for s in 0..b {
        for _ in 0..burn_in {
            graphs.push(random_graph(&mut r, &layout));
            padded.actions.push(0);
            padded.rewards.push(5.0);
            padded.done.push(false);
            padded.valid.push(false);
        }
        for (k, graph) in episode.iter().enumerate() {
            graphs.push(graph.clone());
            let i = s * rest + k;
            padded.actions.push(w_rest.actions[i]);
            padded.rewards.push(w_rest.rewards[i]);
            padded.done.push(w_rest.done[i]);
            padded.valid.push(w_rest.valid[i]);
        }
    }
    let plain: Vec<LocalGraph> = (0..b).flat_map(|_| episode.iter().cloned()).collect();
    let online = QNet::new(config(), 3);
    let target = QNet::new(config(), 4);
    let p = DqnParams {
        gamma: 0.9,
        n_step,
        huber_delta: 1.0,
        group: 1,
        negative_td_weight: 1.0,
        ..DqnParams::default()
    };
    let with_padding = double_dqn_loss(
        &online,
        &target,
        &sequence_batch(&padded, &graphs, burn_in, train),
        &p,
    )
    .unwrap();
    let without = double_dqn_loss(
        &online,
        &target,
        &sequence_batch(&w_rest, &plain, 0, train),
        &p,
    )
    .unwrap();
    let (a, b) = (
        f64::try_from(&with_padding.0).unwrap(),
        f64::try_from(&without.0).unwrap(),
    );
    assert!((a - b).abs() < 1e-6 * b.max(1.0), "{a} vs {b}");
}
