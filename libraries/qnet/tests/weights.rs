//! Weights as bytes and files: exact round trips, and refusal (never a panic) of anything else.
#![allow(clippy::unwrap_used)]

mod common;

use common::{batch_of, config, layout, random_graph, rng, values};
use rand::Rng;
use swarmbridge_qnet::{GraphBatch, QNet, QNetConfig, QNetError};
use swarmbridge_task::LocalGraph;

fn probe(config: &QNetConfig) -> GraphBatch {
    let layout = layout();
    let mut r = rng(11);
    let graphs: Vec<LocalGraph> = (0..6).map(|_| random_graph(&mut r, &layout)).collect();
    batch_of(config, 2, 3, &graphs)
}

fn q(net: &QNet, batch: &GraphBatch) -> Vec<f32> {
    values(&net.forward(batch, None).0)
}

#[test]
fn bytes_round_trip_exactly() {
    tch::set_num_threads(1);
    let config = config();
    let batch = probe(&config);
    let source = QNet::new(config.clone(), 1);
    let mut copy = QNet::new(config.clone(), 2);
    assert_ne!(q(&source, &batch), q(&copy, &batch));
    let bytes = source.to_bytes().unwrap();
    copy.load_bytes(&bytes).unwrap();
    assert_eq!(q(&source, &batch), q(&copy, &batch));
    // The archive's tensor order and serialization id vary, so compare what it loads to.
    let mut again = QNet::new(config, 3);
    again.load_bytes(&copy.to_bytes().unwrap()).unwrap();
    assert_eq!(q(&source, &batch), q(&again, &batch));
}

#[test]
fn files_round_trip_exactly() {
    tch::set_num_threads(1);
    let config = config();
    let batch = probe(&config);
    let source = QNet::new(config.clone(), 3);
    let path =
        std::env::temp_dir().join(format!("swarmbridge-qnet-{}.weights", std::process::id()));
    source.save(&path).unwrap();
    let mut copy = QNet::new(config, 4);
    copy.load(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(q(&source, &batch), q(&copy, &batch));
    assert!(matches!(copy.load(&path), Err(QNetError::Io(_))));
}

#[test]
fn garbage_and_foreign_weights_are_errors_and_change_nothing() {
    tch::set_num_threads(1);
    let config = config();
    let batch = probe(&config);
    let mut net = QNet::new(config.clone(), 5);
    let before = q(&net, &batch);
    let good = QNet::new(config.clone(), 6).to_bytes().unwrap();

    let mut r = rng(12);
    let mut candidates: Vec<(String, Vec<u8>)> = vec![
        ("empty".into(), Vec::new()),
        ("random".into(), (0..4096).map(|_| r.random()).collect()),
        ("truncated".into(), good[..good.len() / 2].to_vec()),
        ("tail".into(), good[good.len() / 2..].to_vec()),
    ];
    for trial in 0..8 {
        let mut flipped = good.clone();
        for _ in 0..16 {
            let at = r.random_range(0..flipped.len());
            flipped[at] ^= r.random_range(1..=255u8);
        }
        candidates.push((format!("flipped {trial}"), flipped));
    }
    // Well-formed weights of other networks: another width, another observation size.
    for other in [
        QNetConfig {
            hidden: 32,
            ..config
        },
        QNetConfig {
            node_features: 12,
            edge_features: 3,
            ..config
        },
        QNetConfig {
            lstm_hidden: 32,
            ..config
        },
    ] {
        candidates.push((
            format!("{other:?}"),
            QNet::new(other, 7).to_bytes().unwrap(),
        ));
    }
    for (what, bytes) in &candidates {
        let result = net.load_bytes(bytes);
        // A flip inside the tensor data leaves a valid file of other values; that is not
        // detectable and not garbage in the sense of this test.
        if what.starts_with("flipped") && result.is_ok() {
            net.load_bytes(&QNet::new(config.clone(), 5).to_bytes().unwrap())
                .unwrap();
            continue;
        }
        assert!(result.is_err(), "{what} was accepted");
        assert_eq!(q(&net, &batch), before, "{what} changed the weights");
    }
}

#[test]
fn copy_from_syncs_a_target_network() {
    tch::set_num_threads(1);
    let config = config();
    let batch = probe(&config);
    let online = QNet::new(config.clone(), 8);
    let mut target = QNet::new(config.clone(), 9);
    target.copy_from(&online).unwrap();
    assert_eq!(q(&online, &batch), q(&target, &batch));
    let clone = online.try_clone().unwrap();
    assert_eq!(q(&online, &batch), q(&clone, &batch));
    let other = QNet::new(
        QNetConfig {
            hidden: 32,
            ..config
        },
        10,
    );
    assert!(target.copy_from(&other).is_err());
}
