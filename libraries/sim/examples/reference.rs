//! Reference runs of the bridging task in process (DESIGN §7): the slot heuristic and the random
//! policy, with the filter on and off, N = 3, printed as a table with the decision-step rate.
//!
//! `cargo run --release -p swarmbridge-sim --example reference [EPISODES]`

use std::time::Instant;

use swarmbridge_sim::ReferenceRunner;
use swarmbridge_task::{EpisodeMetrics, RandomPolicy, SlotHeuristic, Summary, TaskConfig};
use swarmbridge_uav::{Design, ModelConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let episodes: u64 = match std::env::args().nth(1) {
        Some(arg) => arg.parse()?,
        None => 100,
    };
    let design = Design::new(ModelConfig::default())?;
    println!(
        "{:<16} {:<6} {:>15} {:>15} {:>11} {:>10} {:>9} {:>12}",
        "policy",
        "filter",
        "coverage %",
        "interventions",
        "violations",
        "collisions",
        "min d m",
        "dec. steps/s"
    );
    for filter in [true, false] {
        let mut config = TaskConfig::default();
        config.filter.enabled = filter;
        let agents = config.agents;
        let mut runner = ReferenceRunner::new(config, design.clone())?;
        // Evaluation seeds, disjoint from anything a learner would train on.
        let seeds = 1_000_000..1_000_000 + episodes;
        let slot = timed(|| runner.run_episodes(seeds.clone(), |_| vec![SlotHeuristic; agents]));
        let random =
            timed(|| runner.run_episodes(seeds.clone(), |s| RandomPolicy::team(s, agents)));
        for (name, (metrics, seconds)) in [("slot heuristic", slot), ("random", random)] {
            let summary = Summary::of(&metrics);
            let steps: usize = metrics.iter().map(|m| m.decision_steps).sum();
            println!(
                "{:<16} {:<6} {:>15} {:>15} {:>11} {:>10} {:>9.3} {:>12.0}",
                name,
                if filter { "on" } else { "off" },
                format!("{:.1}", summary.coverage_pct),
                format!("{:.1}", summary.interventions),
                summary.safety_violations,
                summary.collisions,
                summary.min_distance_m,
                steps as f64 / seconds,
            );
        }
    }
    Ok(())
}

fn timed(run: impl FnOnce() -> Vec<EpisodeMetrics>) -> (Vec<EpisodeMetrics>, f64) {
    let start = Instant::now();
    let metrics = run();
    (metrics, start.elapsed().as_secs_f64())
}
