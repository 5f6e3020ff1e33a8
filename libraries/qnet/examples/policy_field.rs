//! What a checkpoint's greedy policy does where: for each agent id, the action it chooses at each
//! point of a grid, alone (no neighbours in range), at the first step of an episode, with the two
//! targets fixed. A quick look at what the network learned, against the slot heuristic's answer.
//!
//! ```sh
//! cargo run --release -p swarmbridge-qnet --example policy_field -- EXPERIMENT.toml CHECKPOINT_DIR [T1x T1y T2x T2y]
//! ```

use std::path::PathBuf;

use nalgebra::Vector2;
use swarmbridge_experiment::Experiment;
use swarmbridge_qnet::{QNetConfig, RecurrentState, checkpoint, greedy};
use swarmbridge_task::action::Action;
use swarmbridge_task::observation::{ObservationInput, ObservationLayout};
use swarmbridge_task::policy::SlotHeuristic;

/// The arrow of each action, by index (`(a_x + 1) * 3 + (a_y + 1)`).
const ARROWS: [char; 9] = ['↙', '←', '↖', '↓', '·', '↑', '↘', '→', '↗'];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1).map(PathBuf::from);
    let (Some(experiment), Some(dir)) = (args.next(), args.next()) else {
        return Err("usage: policy_field EXPERIMENT.toml CHECKPOINT_DIR".into());
    };
    tch::set_num_threads(1);
    let experiment = Experiment::load(&experiment)?;
    let layout = ObservationLayout::new(&experiment.task);
    let config = QNetConfig::for_layout(&layout);
    let net = checkpoint::load_online(&dir, &config)?;
    let agents = experiment.task.agents;
    let rest: Vec<f64> = args
        .map(|a| a.to_string_lossy().parse::<f64>())
        .collect::<Result<_, _>>()?;
    let targets = match rest[..] {
        [ax, ay, bx, by] => [Vector2::new(ax, ay), Vector2::new(bx, by)],
        _ => [Vector2::new(0.25, 0.5), Vector2::new(0.85, 0.5)],
    };
    println!(
        "T1 at {:?}, T2 at {:?} (T marks them)",
        targets[0], targets[1]
    );
    for agent in 0..agents {
        let slot = SlotHeuristic::slot(agent, agents, targets);
        println!(
            "\nagent {agent}: greedy action by position (S: its slot {:.2}, {:.2})",
            slot.x, slot.y
        );
        for row in (0..=10).rev() {
            let y = 0.1 * f64::from(row);
            let mut line = format!("y={y:.1} ");
            for col in 0..=20 {
                let position = Vector2::new(0.05 * f64::from(col), y);
                let near = |p: Vector2<f64>| (p - position).norm() < 0.025;
                if targets.iter().any(|&t| near(t)) {
                    line.push('T');
                    continue;
                }
                if near(slot) {
                    line.push('S');
                    continue;
                }
                let graph = layout.build(&ObservationInput {
                    agent,
                    position,
                    last_action: Action::STAY,
                    triggered: false,
                    neighbours: &[],
                    targets,
                })?;
                let mut state = [RecurrentState::zeros(&config)];
                let q = net.act(&[&graph], &mut state)?;
                line.push(ARROWS[greedy(&q[0]).index()]);
            }
            println!("{line}");
        }
    }
    Ok(())
}
