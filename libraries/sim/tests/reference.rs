//! The in-process reference runner: reference runs of the slot heuristic and the random policy
//! (printed with `--nocapture`), the audit failing without the filter, and the filter's traces in
//! observations, rewards and truncation.

use std::time::Instant;

use nalgebra::Vector2;
use swarmbridge_sim::ReferenceRunner;
use swarmbridge_task::observation::{edge, node};
use swarmbridge_task::policy::nearest_action;
use swarmbridge_task::{
    Action, DecisionInput, Policy, RandomPolicy, SlotHeuristic, Summary, TaskConfig,
};
use swarmbridge_uav::{Design, ModelConfig};

fn runner(config: TaskConfig) -> ReferenceRunner {
    let design = Design::new(ModelConfig::default()).expect("the default model designs");
    ReferenceRunner::new(config, design).expect("a valid task")
}

fn unfiltered() -> TaskConfig {
    let mut config = TaskConfig::default();
    config.filter.enabled = false;
    config
}

/// Every agent heads for the arena centre: the filter must hold them apart.
#[derive(Clone, Copy)]
struct Rendezvous;

impl Policy for Rendezvous {
    fn act(&mut self, input: &DecisionInput<'_>) -> Action {
        nearest_action(input.setpoint, input.action_delta, Vector2::new(0.5, 0.5))
    }
}

const SEEDS: std::ops::Range<u64> = 1_000_000..1_000_050;

/// Runs one episode per seed with the policies `policies(seed)` and prints the summary.
fn run<P: Policy>(
    name: &str,
    runner: &mut ReferenceRunner,
    seeds: std::ops::Range<u64>,
    policies: impl FnMut(u64) -> Vec<P>,
) -> Summary {
    let start = Instant::now();
    let metrics = runner.run_episodes(seeds, policies);
    let seconds = start.elapsed().as_secs_f64();
    let summary = Summary::of(&metrics);
    let steps: usize = metrics.iter().map(|m| m.decision_steps).sum();
    println!(
        "{name}: {summary}; {:.0} decision steps/s",
        steps as f64 / seconds
    );
    summary
}

#[test]
fn reference_runs_with_the_filter_on_are_safe() {
    let mut runner = runner(TaskConfig::default());
    let slot = run("slot heuristic, filter on", &mut runner, SEEDS, |_| {
        vec![SlotHeuristic; 3]
    });
    let random = run("random, filter on", &mut runner, SEEDS, |seed| {
        RandomPolicy::team(seed, 3)
    });
    for summary in [&slot, &random] {
        assert_eq!(summary.episodes, 50);
        assert_eq!(summary.safety_violations, 0);
        assert_eq!(summary.collisions, 0);
        assert!(summary.min_distance_m >= 0.3, "{}", summary.min_distance_m);
    }
    // The slot heuristic bridges most of the time, and the filter is exercised.
    assert!(slot.coverage_pct.mean > 60.0, "{}", slot.coverage_pct);
    assert!(slot.interventions.mean > 1.0, "{}", slot.interventions);
    // A bridge needs at least two agents in a precise chain between targets that move away from
    // them: a random walk practically never forms one.
    assert!(random.coverage_pct.mean < 5.0, "{}", random.coverage_pct);
}

#[test]
fn the_audit_sees_violations_without_the_filter() {
    let mut runner = runner(unfiltered());
    let random = run("random, filter off", &mut runner, 0..20, |seed| {
        RandomPolicy::team(seed, 3)
    });
    let together = run("rendezvous, filter off", &mut runner, 0..20, |_| {
        vec![Rendezvous; 3]
    });
    assert!(random.safety_violations > 0);
    assert!(random.interventions.mean.abs() < 1e-12);
    assert!(together.collisions > 0);
    assert!(together.min_distance_m < 0.3);
}

#[test]
fn the_filter_holds_agents_driven_together_apart() {
    let mut runner = runner(TaskConfig::default());
    let together = run("rendezvous, filter on", &mut runner, 0..20, |_| {
        vec![Rendezvous; 3]
    });
    assert_eq!(together.safety_violations, 0);
    assert!(together.min_distance_m >= 0.3);
    // Each pair sits in mutual block once they meet: most (agent, step) pairs are interventions.
    assert!(
        together.interventions.mean > 100.0,
        "{}",
        together.interventions
    );
}

#[test]
fn episodes_are_deterministic_in_their_seed() {
    let mut a = runner(TaskConfig::default());
    let mut b = runner(TaskConfig::default());
    let run = |r: &mut ReferenceRunner, seed| r.run_episode(seed, &mut RandomPolicy::team(seed, 3));
    assert_eq!(run(&mut a, 5), run(&mut b, 5));
    assert_eq!(run(&mut a, 5), run(&mut a, 5));
    assert_ne!(run(&mut a, 5), run(&mut a, 6));
}

/// Runs rendezvous decision steps until some agent is blocked; returns it and its blockers.
fn first_block(runner: &mut ReferenceRunner, policies: &mut [Rendezvous]) -> (usize, Vec<usize>) {
    for _ in 0..100 {
        let step = runner.decision_step(policies);
        if let Some(i) = (0..3).find(|&i| step.triggered(i)) {
            return (i, runner.blocked_by(i).collect());
        }
    }
    panic!("nobody was ever blocked");
}

#[test]
fn a_block_shows_in_the_next_observation() {
    let mut runner = runner(TaskConfig::default());
    runner.reset(3);
    let mut policies = [Rendezvous; 3];
    let (agent, blockers) = first_block(&mut runner, &mut policies);
    assert!(!blockers.is_empty());
    // The next decision step's observations are built from the flags just recorded.
    runner.decision_step(&mut policies);
    let obs = runner.observation(agent);
    let mut flagged = Vec::new();
    for k in 1..obs.max_nodes() {
        let f = obs.node(k);
        if obs.mask()[k] && f[node::IS_AGENT] > 0.5 {
            let id = (f[node::ID] * 3.0).round() as usize - 1;
            if obs.edge(k)[edge::FILTER] > 0.5 {
                flagged.push(id);
            }
        }
    }
    assert_eq!(flagged, blockers);
    assert!(obs.edge(0)[edge::FILTER] < 0.5);
}

#[test]
fn approach_b_penalises_and_approach_c_truncates_on_a_trigger() {
    let mut config = TaskConfig::default();
    config.filter.trigger_penalty = -10.0;
    let mut runner = runner(config.clone());
    runner.reset(3);
    let mut policies = [Rendezvous; 3];
    let step = loop {
        let step = runner.decision_step(&mut policies);
        if step.interventions() > 0 {
            break step;
        }
    };
    assert!(!step.truncated);
    for i in 0..3 {
        let expected = step.team.reward + if step.triggered(i) { -10.0 } else { 0.0 };
        assert!((step.agent_reward(i, &config) - expected).abs() < 1e-12);
    }

    config.filter.truncate_on_trigger = true;
    let mut runner = self::runner(config);
    let episode = runner.run_episode(3, &mut policies);
    assert!(episode.truncated);
    assert!(episode.decision_steps < 100 && episode.interventions > 0);
}
