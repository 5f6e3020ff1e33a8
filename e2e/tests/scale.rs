//! A checkpoint serves any N of its features, through the real processes: the shipped
//! approach-a-demo network (trained at N = 3) flies a swarm of 5, and a checkpoint whose weights
//! cannot serve an experiment is refused before anything is spawned (exit code 2, one line).

use std::path::Path;
use std::process::{Command, Output};

use swarmbridge_e2e::{Scratch, bin_dir};

/// The shipped approach-a-demo checkpoint and its experiment.
fn shipped() -> (std::path::PathBuf, String) {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data");
    let experiment = std::fs::read_to_string(data.join("experiments/approach-a-demo.toml"))
        .unwrap_or_else(|e| panic!("the shipped experiment: {e}"));
    (data.join("checkpoints/approach-a-demo"), experiment)
}

/// `swarmbridge eval` of `checkpoint` on `experiment` (TOML) with `agents` agents.
fn eval(scratch: &Scratch, checkpoint: &Path, experiment: &str, agents: usize) -> Output {
    // The shipped file with fewer arenas and the task's N replaced: later keys would be a
    // duplicate table, so the fields go into the tables the file already has.
    let toml = experiment.replace("arenas = 64", "arenas = 2").replace(
        "[task.filter]",
        &format!("[task]\nagents = {agents}\n\n[task.filter]"),
    );
    let file = scratch.experiment("scale", &toml);
    Command::new(bin_dir().join("swarmbridge"))
        .arg("eval")
        .arg("--experiment")
        .arg(&file)
        .arg("--checkpoint")
        .arg(checkpoint)
        .args(["--episodes", "2", "--log-dir"])
        .arg(scratch.0.join("logs"))
        .arg("--json")
        .arg(scratch.0.join("result.json"))
        .output()
        .unwrap_or_else(|e| panic!("running swarmbridge: {e}"))
}

#[test]
fn the_shipped_network_trained_at_three_flies_five_safely() {
    let scratch = Scratch::new("scale-five");
    let (checkpoint, experiment) = shipped();
    let out = eval(&scratch, &checkpoint, &experiment, 5);
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let result: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(scratch.0.join("result.json")).unwrap_or_default(),
    )
    .unwrap_or_else(|e| panic!("the result file: {e}"));
    assert_eq!(result["episodes"], 2, "{result}");
    assert_eq!(result["safety_violations"], 0, "{result}");
    assert_eq!(result["collisions"], 0, "{result}");
    // Five agent processes flew it.
    for i in 0..5 {
        assert!(
            scratch
                .0
                .join("logs")
                .join(format!("agent{i}.log"))
                .exists(),
            "agent {i} has no log"
        );
    }
}

#[test]
fn a_checkpoint_that_cannot_serve_is_refused_before_anything_is_spawned() {
    let scratch = Scratch::new("scale-refused");
    let (shipped_checkpoint, experiment) = shipped();
    // The shipped weights with one-hot ids asked for: a node feature per agent more.
    let checkpoint = scratch.0.join("checkpoint");
    std::fs::create_dir_all(&checkpoint).unwrap_or_else(|e| panic!("{e}"));
    for file in ["online.ot", "state.json"] {
        std::fs::copy(shipped_checkpoint.join(file), checkpoint.join(file))
            .unwrap_or_else(|e| panic!("copying {file}: {e}"));
    }
    let one_hot = experiment.replace(
        "filter_feature = \"edge\"",
        "filter_feature = \"edge\"\nid = \"one-hot\"",
    );
    assert_ne!(
        one_hot, experiment,
        "the experiment file changed its observation table"
    );
    let out = eval(&scratch, &checkpoint, &one_hot, 5);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "{stderr}");
    assert!(errors[0].contains("node_features"), "{stderr}");
    assert!(
        !scratch.0.join("logs").join("world.log").exists(),
        "nothing is spawned"
    );
    // The same copy on the experiment it fits is served (the refusal is about the fit, not
    // the copy): see the test above for the run itself; here only that it gets past the check.
    let fits = eval(&scratch, &checkpoint, &experiment, 3);
    assert!(
        fits.status.success(),
        "{}",
        String::from_utf8_lossy(&fits.stderr)
    );
}

/// The main job's command (`scripts/main.sh`): one table of every entry on the same episodes, the
/// paper's row below, and none of the evaluations' episode lines before it (they are in each
/// row's result file).
#[test]
fn the_main_jobs_comparison_prints_one_table_of_its_entries() {
    let scratch = Scratch::new("compare");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data");
    let out = Command::new(bin_dir().join("swarmbridge"))
        .args([
            "compare",
            "approach-a-demo",
            "slot",
            "random",
            "--episodes",
            "2",
        ])
        .arg("--data")
        .arg(&data)
        .arg("--log-dir")
        .arg(scratch.0.join("logs"))
        .output()
        .unwrap_or_else(|e| panic!("running swarmbridge: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows: Vec<&str> = stdout.lines().filter(|l| l.starts_with("| ")).collect();
    let names: Vec<&str> = rows
        .iter()
        .filter_map(|r| r.split('|').nth(1).map(str::trim))
        .collect();
    assert_eq!(
        names,
        [
            "Experiment",
            "approach-a-demo",
            "slot",
            "random",
            "paper: approach A"
        ],
        "{stdout}"
    );
    assert!(
        stdout.contains("on the same 2 evaluation episodes"),
        "{stdout}"
    );
    // An episode line is `arena  0 episode   1: coverage …` (`runs::run_swarm`).
    assert!(
        !stdout.lines().any(|l| l.starts_with("arena ")),
        "episode lines printed:\n{stdout}"
    );
}
