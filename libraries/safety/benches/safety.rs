//! Criterion benchmarks of the safety filter's hot path.

#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;
use std::hint::black_box;
use swarmbridge_safety::{Claim, PairTest, SetGeometry, decide};
use swarmbridge_uav::{Design, ModelConfig};

fn geometry(test: PairTest) -> SetGeometry {
    SetGeometry::new(
        &Design::new(ModelConfig::default()).expect("default model designs"),
        test,
        0.0,
    )
}

fn pairwise(c: &mut Criterion) {
    let sets = geometry(PairTest::Projected);
    let near = Vector2::new(1.25, 0.3);
    c.bench_function("pair_check_projected", |b| {
        b.iter(|| sets.conflict(black_box(Vector2::zeros()), black_box(near)))
    });
    // The worst case of the projected test: the exact point-to-ellipse distance, needed only in the
    // annulus between the discs that bound the ellipse (empty for the default, round projection).
    c.bench_function("projected_distance_exact", |b| {
        b.iter(|| sets.projected_distance(black_box(Vector2::new(1.3, 0.4))))
    });
    let full = geometry(PairTest::FullState);
    c.bench_function("pair_check_full_state", |b| {
        b.iter(|| full.conflict(black_box(Vector2::zeros()), black_box(near)))
    });
}

fn algorithm1(c: &mut Criterion) {
    let sets = geometry(PairTest::Projected);
    // Eight neighbours on a ring at 1.2–1.6 m: some block, some need the exact test; one pending.
    let claims: Vec<(u16, Claim)> = (0..8u16)
        .map(|k| {
            let a = f64::from(k) * std::f64::consts::TAU / 8.0;
            let r = 1.2 + 0.05 * f64::from(k);
            let sp = Vector2::new(a.cos(), a.sin()) * r;
            let pending = (k == 3).then(|| sp * 1.1);
            (
                k,
                Claim {
                    setpoint: sp,
                    pending,
                },
            )
        })
        .collect();
    let proposed = Vector2::new(0.2, 0.0);
    c.bench_function("algorithm1_8_neighbours", |b| {
        b.iter(|| {
            decide(
                &sets,
                black_box(proposed),
                claims.iter().map(|(id, claim)| (*id, claim)),
            )
        })
    });
}

criterion_group!(benches, pairwise, algorithm1);
criterion_main!(benches);
