//! `swarmbridge grid` through the real processes: a grid of two experiments trains and evaluates
//! each run, records it in the report and writes the table; run again after its run directories
//! are gone, it trains nothing and rewrites the report from the records; a grid whose setting has
//! changed since the records were made refuses them.

#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::Command;

use swarmbridge_e2e::{Scratch, bin_dir, succeeded};

/// Environment steps of every run: a few gradient steps, enough for a checkpoint to evaluate.
const ENV_STEPS: u64 = 600;

/// Evaluation episodes of every run.
const EVAL_EPISODES: usize = 2;

fn experiment(name: &str) -> String {
    format!(
        "name = \"{name}\"\npolicy = \"learned\"\n[run]\narenas = 2\n\
         [learning]\nlearning_starts = 200\nbatch_size = 8\nburn_in = 2\ntrain_steps = 4\n\
         n_step = 2\nenv_steps_per_gradient_step = 4.0\ntarget_update = 25\nweights_every = 10\n\
         checkpoint_every = 100\nreplay_capacity = 5000\n"
    )
}

fn grid_file(env_steps: u64) -> String {
    format!(
        "experiments = [\"g-a.toml\", \"g-b.toml\"]\nseeds = [1]\nenv_steps = {env_steps}\n\
         eval_episodes = {EVAL_EPISODES}\n"
    )
}

fn grid(file: &Path, out: &Path, report: &Path) -> Command {
    let mut cmd = Command::new(bin_dir().join("swarmbridge"));
    cmd.args(["grid", file.to_str().unwrap(), "--out"])
        .arg(out)
        .arg("--report")
        .arg(report)
        .args(["--insecure", "--lease-ms", "500"]);
    cmd
}

#[test]
fn a_grid_trains_records_and_reports_each_run_once() {
    let scratch = Scratch::new("grid");
    scratch.experiment("g-a", &experiment("g-a"));
    scratch.experiment("g-b", &experiment("g-b"));
    let file = scratch.experiment("grid", &grid_file(ENV_STEPS));
    let (out, report) = (scratch.0.join("runs"), scratch.0.join("report"));

    let first = succeeded(&mut grid(&file, &out, &report));
    let said = String::from_utf8_lossy(&first.stderr).into_owned();
    assert_eq!(said.matches("grid: run ").count(), 2, "{said}");
    for name in ["g-a", "g-b"] {
        let path = report.join("runs").join(format!("{name}-s1.json"));
        let record: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(record["env_steps"], ENV_STEPS, "{record}");
        assert_eq!(record["eval"]["episodes"], EVAL_EPISODES, "{record}");
        assert_eq!(record["eval"]["violations"], 0, "{record}");
        assert_eq!(record["training_violations"], 0, "{record}");
    }
    let table = std::fs::read_to_string(report.join("table.md")).unwrap();
    assert!(table.contains("g-a") && table.contains("g-b"), "{table}");

    // The run directories lost: the records stand for them, and nothing is trained again.
    std::fs::remove_dir_all(&out).unwrap();
    std::fs::remove_file(report.join("table.md")).unwrap();
    let again = succeeded(&mut grid(&file, &out, &report));
    let said = String::from_utf8_lossy(&again.stderr).into_owned();
    assert_eq!(said.matches("done (recorded in").count(), 2, "{said}");
    assert!(!said.contains("grid: run "), "{said}");
    assert_eq!(
        std::fs::read_to_string(report.join("table.md")).unwrap(),
        table,
        "the report made from the records is the one made from the runs"
    );

    // Negative control: records of 600 steps do not stand for runs of 700.
    std::fs::write(&file, grid_file(ENV_STEPS + 100)).unwrap();
    let changed = grid(&file, &out, &report).output().unwrap();
    let said = String::from_utf8_lossy(&changed.stderr).into_owned();
    assert!(!changed.status.success(), "{said}");
    assert!(said.contains("delete the record"), "{said}");
}
