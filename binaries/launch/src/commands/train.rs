//! `swarmbridge train`: spawn a world, N agents and a learner, and train the shared Q-network for
//! the experiment's environment steps ([`crate::training`]), then evaluate the final checkpoint.

use std::path::PathBuf;

use anyhow::{Result, bail};
use swarmbridge_experiment::{Experiment, RunDir};
use swarmbridge_qnet::checkpoint;

use crate::evaluation::{EvalSwarm, evaluate};
use crate::runs::{SecurityArgs, print_row};
use crate::training::{create, train};

/// Arguments of `swarmbridge train`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment file (TOML, see experiments/); its policy is taken to be "learned".
    #[arg(long, required_unless_present = "resume")]
    experiment: Option<PathBuf>,
    /// Run directory (default: runs/<experiment name>-<unix time>).
    #[arg(long, conflicts_with = "resume")]
    run_dir: Option<PathBuf>,
    /// Continue the training in this run directory from its checkpoint (after a crash or a kill).
    #[arg(long, conflicts_with = "experiment")]
    resume: Option<PathBuf>,
    /// Environment steps (overrides the experiment's `learning.env_steps`).
    #[arg(long)]
    env_steps: Option<u64>,
    /// Episodes of the evaluation that follows training (written to `<run>/eval.json`); 0 skips it.
    #[arg(long, default_value_t = 100)]
    eval_episodes: usize,
    /// Transport lease of every process, ms.
    #[arg(long, default_value_t = 1000)]
    lease_ms: u64,
    #[command(flatten)]
    security: SecurityArgs,
}

/// Runs the command.
pub async fn run(args: &Args) -> Result<()> {
    let run_dir = match (&args.resume, &args.experiment) {
        (Some(dir), _) => {
            let run_dir = RunDir::new(dir);
            if checkpoint::load_state(&run_dir.checkpoint()).is_err() {
                eprintln!(
                    "no checkpoint in {} yet: starting the training afresh",
                    dir.display()
                );
            }
            run_dir
        }
        (None, Some(file)) => {
            let mut experiment = Experiment::load(file)?;
            if let Some(steps) = args.env_steps {
                experiment.learning.env_steps = steps;
            }
            let run_dir = RunDir::new(args.run_dir.clone().unwrap_or_else(|| {
                let secs = std::time::UNIX_EPOCH.elapsed().map_or(0, |d| d.as_secs());
                PathBuf::from("runs").join(format!("{}-{secs}", experiment.name))
            }));
            create(experiment, &run_dir)?;
            run_dir
        }
        (None, None) => bail!("give --experiment FILE or --resume RUN_DIR"),
    };
    train(&run_dir, args.lease_ms, args.security.security()).await?;
    if args.eval_episodes > 0 {
        let experiment = run_dir.load_experiment()?;
        let summary = evaluate(
            &experiment,
            &run_dir.checkpoint(),
            args.eval_episodes,
            EvalSwarm::new(run_dir.eval_logs(), args.lease_ms, args.security.security()),
        )
        .await?;
        print_row(&summary);
        summary.write_json(&run_dir.eval_summary())?;
    }
    Ok(())
}
