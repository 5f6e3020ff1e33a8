//! Can the Q-network represent the slot heuristic? Trains it by supervised learning (its Q-values
//! as the logits of a classifier) to choose the slot heuristic's action for an agent alone, at a
//! random position, with random targets, and prints the accuracy on unseen cases. A network that
//! cannot learn this from clean labels cannot learn it from rewards either; one that can says the
//! limit of a training is the learning signal, not the architecture.
//!
//! ```sh
//! cargo run --release -p swarmbridge-qnet --example imitate_slot -- [STEPS]
//! cargo run --release -p swarmbridge-qnet --example imitate_slot -- --checkpoint DIR EXPERIMENT
//! ```
//!
//! With `--checkpoint` it trains nothing and prints how often a trained network's greedy action
//! (at an episode's first step, the recurrent state zero) is the heuristic's on the same unseen
//! cases: how far a run learning from the heuristic's demonstrations has come.

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarmbridge_experiment::Experiment;
use swarmbridge_qnet::{GraphBatch, QNet, QNetConfig, checkpoint};
use swarmbridge_task::action::{ACTIONS, Action};
use swarmbridge_task::config::TaskConfig;
use swarmbridge_task::observation::{LocalGraph, ObservationInput, ObservationLayout};
use swarmbridge_task::policy::{DecisionInput, Policy, SlotHeuristic};
use tch::nn::OptimizerConfig;
use tch::{Kind, Tensor, nn};

const BATCH: usize = 256;

/// An isolated agent's observation and the slot heuristic's action for it.
fn case(layout: &ObservationLayout, task: &TaskConfig, rng: &mut ChaCha8Rng) -> (LocalGraph, i64) {
    let mut point = || Vector2::new(rng.random::<f64>(), rng.random::<f64>());
    let t1 = point();
    let mut t2 = point();
    while !(0.4..=0.8).contains(&(t2 - t1).norm()) {
        t2 = point();
    }
    let position = point();
    let agent = rng.random_range(0..task.agents);
    let last_action = Action::from_index(rng.random_range(0..ACTIONS)).unwrap_or(Action::STAY);
    let targets = [t1, t2];
    let graph = layout
        .build(&ObservationInput {
            agent,
            position,
            last_action,
            triggered: false,
            neighbours: &[],
            targets,
        })
        .unwrap_or_else(|_| layout.empty());
    let label = SlotHeuristic.act(&DecisionInput {
        agent,
        agents: task.agents,
        setpoint: position,
        action_delta: task.action_delta,
        targets,
        observation: &graph,
    });
    (graph, label.index() as i64)
}

fn batch(
    config: &QNetConfig,
    layout: &ObservationLayout,
    task: &TaskConfig,
    rng: &mut ChaCha8Rng,
) -> Result<(GraphBatch, Tensor), Box<dyn std::error::Error>> {
    let cases: Vec<_> = (0..BATCH).map(|_| case(layout, task, rng)).collect();
    let graphs: Vec<&LocalGraph> = cases.iter().map(|c| &c.0).collect();
    let labels: Vec<i64> = cases.iter().map(|c| c.1).collect();
    Ok((
        GraphBatch::from_graphs(config, BATCH, 1, &graphs)?,
        Tensor::from_slice(&labels),
    ))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    tch::set_num_threads(1);
    let (task, trained) = match args.as_slice() {
        [flag, dir, experiment] if flag == "--checkpoint" => {
            let experiment = Experiment::load(std::path::Path::new(experiment))?;
            (experiment.task, Some(std::path::PathBuf::from(dir)))
        }
        _ => (TaskConfig::default(), None),
    };
    let steps: usize = match (&trained, args.first()) {
        (None, Some(s)) => s.parse()?,
        _ => 3000,
    };
    let layout = ObservationLayout::new(&task);
    let config = QNetConfig::for_layout(&layout);
    let net = match &trained {
        Some(dir) => checkpoint::load_online(dir, &config)?,
        None => QNet::try_new(config.clone(), 0)?,
    };
    let mut opt = nn::Adam::default().build(net.var_store(), 1e-3)?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut test_rng = ChaCha8Rng::seed_from_u64(2);
    let test: Vec<_> = (0..8)
        .map(|_| batch(&config, &layout, &task, &mut test_rng))
        .collect::<Result<_, _>>()?;
    let accuracy = |net: &QNet| {
        let _guard = tch::no_grad_guard();
        let (hits, total) = test.iter().fold((0.0, 0.0), |(h, n), (graphs, labels)| {
            let (q, _) = net.forward(graphs, None);
            let chosen = q.squeeze_dim(1).argmax(-1, false);
            let hit = chosen
                .eq_tensor(labels)
                .to_kind(Kind::Float)
                .sum(Kind::Float);
            (h + hit.double_value(&[]), n + BATCH as f64)
        });
        hits / total
    };
    if let Some(dir) = &trained {
        println!(
            "{}: the heuristic's action in {:.3} of the cases (chance 0.111)",
            dir.display(),
            accuracy(&net)
        );
        return Ok(());
    }
    println!("step 0: accuracy {:.3} (chance 0.111)", accuracy(&net));
    for step in 1..=steps {
        let (graphs, labels) = batch(&config, &layout, &task, &mut rng)?;
        let (q, _) = net.forward(&graphs, None);
        let loss = q
            .squeeze_dim(1)
            .log_softmax(-1, Kind::Float)
            .nll_loss(&labels);
        opt.backward_step(&loss);
        if step % 500 == 0 {
            println!(
                "step {step}: loss {:.3}, accuracy {:.3}",
                loss.double_value(&[]),
                accuracy(&net)
            );
        }
    }
    Ok(())
}
