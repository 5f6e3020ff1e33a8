//! Criterion benchmarks of the UAV model's hot path.

#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use swarmbridge_uav::state::{State, idx, setpoint_state};
use swarmbridge_uav::{Design, ModelConfig};

fn rk4_step(c: &mut Criterion) {
    let design = Design::new(ModelConfig::default()).expect("default model designs");
    let sp = setpoint_state(nalgebra::Vector2::new(0.2, 0.0), 0.0);
    let mut x = State::zeros();
    x[idx::VX] = 0.1;
    c.bench_function("closed_loop_rk4_step", |b| {
        b.iter(|| design.rk4_step(black_box(&x), black_box(&sp)))
    });
}

fn design(c: &mut Criterion) {
    c.bench_function("design_default_model", |b| {
        b.iter(|| Design::new(black_box(ModelConfig::default())).map(|d| d.c()))
    });
}

criterion_group!(benches, rk4_step, design);
criterion_main!(benches);
