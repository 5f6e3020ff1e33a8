//! The network's contract with its two callers: shapes, padding, permutation invariance, and
//! agreement between step-by-step inference and sequence training.
#![allow(clippy::unwrap_used)]

mod common;

use common::{batch_of, config, flatten, layout, max_abs_diff, random_graph, rng, values};
use rand::Rng;
use swarmbridge_qnet::{ACTIONS, GraphBatch, QNet, QNetConfig, QNetError, RecurrentState};
use swarmbridge_task::LocalGraph;
use tch::Tensor;

#[test]
fn shapes_and_finite_q_with_padding_and_an_empty_graph() {
    tch::set_num_threads(1);
    let layout = layout();
    let config = config();
    let net = QNet::new(config.clone(), 1);
    let mut r = rng(1);
    let (b, t) = (3, 4);
    let mut graphs: Vec<LocalGraph> = (0..b * t).map(|_| random_graph(&mut r, &layout)).collect();
    // One step is all padding, node 0 included.
    graphs[5] = layout.empty();
    assert!(graphs.iter().any(|g| g.node_count() < g.max_nodes()));
    let batch = batch_of(&config, b, t, &graphs);
    let (q, (h, c)) = net.forward(&batch, None);
    assert_eq!(q.size(), [3, 4, ACTIONS as i64]);
    assert_eq!(h.size(), [3, config.lstm_hidden as i64]);
    assert_eq!(c.size(), [3, config.lstm_hidden as i64]);
    assert!(values(&q).iter().all(|v| v.is_finite()));
    assert!(values(&h).iter().chain(&values(&c)).all(|v| v.is_finite()));

    // A batch of nothing but padding is finite too.
    let empty = vec![layout.empty(); 2];
    let (q, _) = net.forward(&batch_of(&config, 2, 1, &empty), None);
    assert!(values(&q).iter().all(|v| v.is_finite()));
}

#[test]
fn the_same_seed_gives_the_same_network() {
    tch::set_num_threads(1);
    let layout = layout();
    let config = config();
    let mut r = rng(2);
    let graphs: Vec<LocalGraph> = (0..4).map(|_| random_graph(&mut r, &layout)).collect();
    let batch = batch_of(&config, 2, 2, &graphs);
    let q = |seed| values(&QNet::new(config.clone(), seed).forward(&batch, None).0);
    assert_eq!(q(7), q(7));
    assert!(max_abs_diff(&q(7), &q(8)) > 1e-4);
}

/// Overwrites every padding slot's node and edge features with `value(i)`.
fn poison(config: &QNetConfig, nodes: &mut [f32], edges: &mut [f32], mask: &[bool], seed: u64) {
    let mut r = rng(seed);
    for (slot, &real) in mask.iter().enumerate() {
        if real {
            continue;
        }
        let mut garbage = || match r.random_range(0..6) {
            0 => f32::NAN,
            1 => f32::INFINITY,
            2 => f32::NEG_INFINITY,
            _ => r.random_range(-1e30..1e30),
        };
        let n = config.node_features;
        nodes[slot * n..(slot + 1) * n].fill_with(&mut garbage);
        let e = config.edge_features;
        edges[slot * e..(slot + 1) * e].fill_with(&mut garbage);
    }
}

#[test]
fn padding_contents_never_reach_q() {
    tch::set_num_threads(1);
    let layout = layout();
    let config = config();
    let net = QNet::new(config.clone(), 3);
    let mut r = rng(3);
    let (b, t) = (4, 3);
    let mut graphs: Vec<LocalGraph> = (0..b * t).map(|_| random_graph(&mut r, &layout)).collect();
    graphs[0] = layout.empty();
    let refs: Vec<&LocalGraph> = graphs.iter().collect();
    let (nodes, edges, mask) = flatten(&refs);
    let clean = GraphBatch::from_slices(&config, b, t, &nodes, &edges, &mask).unwrap();
    let (q_clean, (h_clean, _)) = net.forward(&clean, None);
    for seed in 0..3 {
        let (mut n2, mut e2) = (nodes.clone(), edges.clone());
        poison(&config, &mut n2, &mut e2, &mask, seed);
        let dirty = GraphBatch::from_slices(&config, b, t, &n2, &e2, &mask).unwrap();
        let (q_dirty, (h_dirty, _)) = net.forward(&dirty, None);
        // Bit for bit: padding is zeroed on entry, not merely down-weighted.
        assert_eq!(values(&q_clean), values(&q_dirty));
        assert_eq!(values(&h_clean), values(&h_dirty));
    }
}

#[test]
fn permuting_neighbour_slots_leaves_q_unchanged() {
    tch::set_num_threads(1);
    let layout = layout();
    let config = config();
    let net = QNet::new(config.clone(), 4);
    let mut r = rng(4);
    let (b, t) = (3, 5);
    let graphs: Vec<LocalGraph> = (0..b * t).map(|_| random_graph(&mut r, &layout)).collect();
    let refs: Vec<&LocalGraph> = graphs.iter().collect();
    let (nodes, edges, mask) = flatten(&refs);
    let reference = values(
        &net.forward(
            &GraphBatch::from_slices(&config, b, t, &nodes, &edges, &mask).unwrap(),
            None,
        )
        .0,
    );
    let (k, nf, ef) = (config.max_nodes, config.node_features, config.edge_features);
    // Slot 0 stays; slots 1..K are permuted (a different permutation per graph), padding with them.
    for trial in 0..3u64 {
        let mut pr = rng(100 + trial);
        let (mut n2, mut e2, mut m2) = (nodes.clone(), edges.clone(), mask.clone());
        for g in 0..b * t {
            let mut perm: Vec<usize> = (1..k).collect();
            for i in (1..perm.len()).rev() {
                perm.swap(i, pr.random_range(0..=i));
            }
            for (to, &from) in (1..k).zip(&perm) {
                let (src, dst) = (g * k + from, g * k + to);
                n2[dst * nf..(dst + 1) * nf].copy_from_slice(&nodes[src * nf..(src + 1) * nf]);
                e2[dst * ef..(dst + 1) * ef].copy_from_slice(&edges[src * ef..(src + 1) * ef]);
                m2[dst] = mask[src];
            }
        }
        assert_ne!(m2, mask, "the permutation moved no padding");
        let permuted = GraphBatch::from_slices(&config, b, t, &n2, &e2, &m2).unwrap();
        let q = values(&net.forward(&permuted, None).0);
        let diff = max_abs_diff(&q, &reference);
        assert!(diff < 1e-5, "trial {trial}: {diff}");
    }
}

#[test]
fn act_step_by_step_equals_forward_over_the_sequence() {
    tch::set_num_threads(1);
    let layout = layout();
    let config = config();
    let net = QNet::new(config.clone(), 5);
    let mut r = rng(5);
    let (b, t) = (4, 8);
    let mut graphs: Vec<LocalGraph> = (0..b * t).map(|_| random_graph(&mut r, &layout)).collect();
    graphs[b * t - 1] = layout.empty();
    let batch = batch_of(&config, b, t, &graphs);
    let (q_seq, (h_seq, c_seq)) = net.forward(&batch, None);
    let q_seq = values(&q_seq);

    let mut states = vec![RecurrentState::zeros(&config); b];
    for step in 0..t {
        let now: Vec<&LocalGraph> = (0..b).map(|arena| &graphs[arena * t + step]).collect();
        let q = net.act(&now, &mut states).unwrap();
        assert_eq!(q.len(), b);
        for (arena, q) in q.iter().enumerate() {
            let at = (arena * t + step) * ACTIONS;
            let diff = max_abs_diff(q, &q_seq[at..at + ACTIONS]);
            assert!(diff < 1e-5, "arena {arena} step {step}: {diff}");
        }
    }
    let h: Vec<f32> = states.iter().flat_map(|s| s.h.clone()).collect();
    let c: Vec<f32> = states.iter().flat_map(|s| s.c.clone()).collect();
    assert!(max_abs_diff(&h, &values(&h_seq)) < 1e-5);
    assert!(max_abs_diff(&c, &values(&c_seq)) < 1e-5);

    // Forward from a carried state continues the sequence as well.
    let first = batch_of(
        &config,
        b,
        3,
        &(0..b * 3)
            .map(|i| graphs[i / 3 * t + i % 3].clone())
            .collect::<Vec<_>>(),
    );
    let rest = batch_of(
        &config,
        b,
        t - 3,
        &(0..b * (t - 3))
            .map(|i| graphs[i / (t - 3) * t + 3 + i % (t - 3)].clone())
            .collect::<Vec<_>>(),
    );
    let (_, (h, c)) = net.forward(&first, None);
    let (q_rest, _) = net.forward(&rest, Some((&h, &c)));
    let q_rest = values(&q_rest);
    for arena in 0..b {
        let whole = &q_seq[(arena * t + 3) * ACTIONS..(arena + 1) * t * ACTIONS];
        let part = &q_rest[arena * (t - 3) * ACTIONS..(arena + 1) * (t - 3) * ACTIONS];
        assert!(max_abs_diff(whole, part) < 1e-5);
    }
}

#[test]
fn mismatched_inputs_are_errors() {
    tch::set_num_threads(1);
    let layout = layout();
    let config = config();
    let net = QNet::new(config.clone(), 6);
    let graph = random_graph(&mut rng(6), &layout);

    // One state for two arenas; a state of the wrong width.
    let mut states = vec![RecurrentState::zeros(&config)];
    assert!(matches!(
        net.act(&[&graph, &graph], &mut states),
        Err(QNetError::Shape { .. })
    ));
    states[0].h.pop();
    assert!(net.act(&[&graph], &mut states).is_err());
    assert!(net.act(&[], &mut []).unwrap().is_empty());

    // A graph of another task (N = 4).
    let other = swarmbridge_task::ObservationLayout::new(&swarmbridge_task::TaskConfig {
        agents: 4,
        ..Default::default()
    })
    .empty();
    let mut states = vec![RecurrentState::zeros(&config)];
    assert!(net.act(&[&other], &mut states).is_err());
    assert!(GraphBatch::from_graphs(&config, 1, 1, &[&other]).is_err());
    assert!(GraphBatch::from_graphs(&config, 2, 1, &[&graph]).is_err());
    assert!(GraphBatch::from_slices(&config, 1, 1, &[0.0; 3], &[0.0; 20], &[false; 5]).is_err());

    // A state tensor of the wrong batch size.
    let batch = batch_of(&config, 2, 1, &[graph.clone(), graph]);
    let h = Tensor::zeros(
        [3, config.lstm_hidden as i64],
        (tch::Kind::Float, tch::Device::Cpu),
    );
    assert!(net.f_forward(&batch, Some((&h, &h))).is_err());
    assert!(QNet::try_new(QNetConfig { heads: 5, ..config }, 0).is_err());
}

#[test]
fn padding_is_the_same_as_absence() {
    tch::set_num_threads(1);
    let layout = layout();
    let config = config();
    let net = QNet::new(config.clone(), 7);
    // The weights do not depend on the slot count, so a 3-slot network can share them.
    let small_config = QNetConfig {
        max_nodes: 3,
        ..config
    };
    let mut small = QNet::new(small_config.clone(), 8);
    small.load_bytes(&net.to_bytes().unwrap()).unwrap();
    let mut r = rng(7);
    let (b, t) = (3, 4);
    let graphs: Vec<LocalGraph> = (0..b * t).map(|_| random_graph(&mut r, &layout)).collect();
    let refs: Vec<&LocalGraph> = graphs.iter().collect();
    let (mut nodes, mut edges, mut mask) = flatten(&refs);
    let (k, nf, ef) = (config.max_nodes, config.node_features, config.edge_features);
    // Keep slots 0..3 of every graph, pad out the rest of the 5-slot version.
    let (mut small_nodes, mut small_edges, mut small_mask) = (Vec::new(), Vec::new(), Vec::new());
    for g in 0..b * t {
        for slot in 0..k {
            let at = g * k + slot;
            if slot < 3 {
                small_nodes.extend_from_slice(&nodes[at * nf..(at + 1) * nf]);
                small_edges.extend_from_slice(&edges[at * ef..(at + 1) * ef]);
                small_mask.push(mask[at]);
            } else {
                mask[at] = false;
                nodes[at * nf..(at + 1) * nf].fill(7.0);
                edges[at * ef..(at + 1) * ef].fill(-7.0);
            }
        }
    }
    let padded = GraphBatch::from_slices(&config, b, t, &nodes, &edges, &mask).unwrap();
    let absent =
        GraphBatch::from_slices(&small_config, b, t, &small_nodes, &small_edges, &small_mask)
            .unwrap();
    let diff = max_abs_diff(
        &values(&net.forward(&padded, None).0),
        &values(&small.forward(&absent, None).0),
    );
    assert!(diff < 1e-5, "{diff}");
}

#[test]
fn networks_move_between_threads() {
    fn send<T: Send>() {}
    send::<QNet>();
    send::<swarmbridge_qnet::Trainer>();
}
