//! Learning through the real processes: `swarmbridge train` spawns a world, three agents and a
//! learner over loopback Zenoh; the learner trains on what the agents send, pushes weights they
//! act with, checkpoints, resumes after being killed, and survives being frozen.

#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use swarmbridge_e2e::{Scratch, bin_dir, succeeded};
use swarmbridge_experiment::RunDir;
use swarmbridge_qnet::checkpoint::{self, CheckpointState};

/// A small, quick training: 4 arenas, a short replay window, a gradient step every 2
/// environment steps, frequent pushes and checkpoints.
///
/// The agents explore at random throughout (ε = 1) and γ is short (0.5), so that what the
/// learner fits is stationary: the data's distribution does not move with the policy and the
/// values settle within a few target syncs. With DESIGN's ε decay and γ = 0.99 the loss of a
/// short run rises as the values grow toward their scale, whether or not the learner learns; a
/// falling loss then says nothing (and the assertion was flaky on a faster machine).
/// `learning`: more `[learning]` lines.
fn experiment_with(env_steps: u64, checkpoint_every: u64, learning: &str) -> String {
    format!(
        "name = \"e2e-learning\"\npolicy = \"learned\"\n[run]\narenas = 4\nseed = 3\n\
         [learning]\nenv_steps = {env_steps}\nlearning_starts = 400\nbatch_size = 8\nburn_in = 4\n\
         train_steps = 8\nn_step = 2\ngamma = 0.5\nenv_steps_per_gradient_step = 2.0\n\
         target_update = 25\nweights_every = 10\ncheckpoint_every = {checkpoint_every}\n\
         replay_capacity = 20000\nepsilon_start = 1.0\nepsilon_end = 1.0\n{learning}"
    )
}

fn swarmbridge(args: &[&str]) -> Command {
    let mut cmd = Command::new(bin_dir().join("swarmbridge"));
    cmd.args(args).env("RUST_LOG", "info");
    cmd
}

/// `swarmbridge train` of experiment `file` into `run`, evaluating `eval` episodes after.
fn train(file: &Path, run: &Path, eval: &str) -> Command {
    swarmbridge(&[
        "train",
        "--experiment",
        file.to_str().unwrap(),
        "--run-dir",
        run.to_str().unwrap(),
        "--eval-episodes",
        eval,
        "--lease-ms",
        "500",
    ])
}

/// [`train`] started in the background, its terminal output discarded (the logs are in `run`).
fn train_in_background(file: &Path, run: &Path) -> std::process::Child {
    train(file, run, "0")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// `(step, value)` of every scalar `tag` in a run's metrics.
fn scalars(run: &Path, tag: &str) -> Vec<(u64, f64)> {
    swarmbridge_dashboard::read_metrics(RunDir::new(run).metrics())
        .unwrap()
        .into_iter()
        .filter(|s| s.tag == tag)
        .map(|s| (s.step, s.value))
        .collect()
}

fn state(run: &Path) -> CheckpointState {
    checkpoint::load_state(&RunDir::new(run).checkpoint()).unwrap()
}

#[test]
fn a_short_training_learns_pushes_weights_and_its_checkpoint_evaluates() {
    short_training_learns("learning", "");
}

/// The same with the agents' values decomposed (the replay groups an arena's three episodes,
/// the loss mixes them), hysteretic, and half the episodes flown by the slot heuristic as
/// demonstrations: the learner gets its joint samples and the demonstrators' marks through the
/// real processes, and learns from them.
#[test]
fn a_short_value_decomposed_hysteretic_training_with_demonstrations_learns_too() {
    let (_scratch, run) = short_training_learns(
        "learning-vdn",
        "mixing = \"vdn\"\nnegative_td_weight = 0.5\n\
         demonstration_episodes = 0.5\nlarge_margin_weight = 1.0\n",
    );
    let received = scalars(&run, "transitions/received");
    let demonstrated = scalars(&run, "transitions/demonstrated");
    let (Some(&(_, received)), Some(&(_, demonstrated))) = (received.last(), demonstrated.last())
    else {
        panic!("no transition counts in the metrics");
    };
    let share = demonstrated / received;
    // Whole episodes are picked, about 60 of them: the share is coarse.
    assert!(
        (0.2..0.8).contains(&share),
        "{demonstrated} of {received} demonstrated"
    );
    // The demonstrator's episodes are logged apart from the policy's own.
    let (own, flown) = (
        scalars(&run, "episode/coverage").len(),
        scalars(&run, "demonstration/coverage").len(),
    );
    assert!(
        own > 0 && flown > 0,
        "{own} own episodes, {flown} demonstrations"
    );
}

/// The same with QMIX: the learner trains a mixer of the three agents' values beside the network
/// and checkpoints it; the agents, which never see the mixer, evaluate the checkpoint.
#[test]
fn a_short_qmix_training_learns_and_checkpoints_its_mixer() {
    let (_scratch, run) =
        short_training_learns("learning-qmix", "mixing = \"qmix\"\nmixer_embed = 8\n");
    assert_eq!(state(&run).mixer.map(|m| m.agents), Some(3));
    assert!(run.join("checkpoint/mixer.ot").exists());
    assert!(run.join("checkpoint/mixer-target.ot").exists());
}

/// Trains experiment [`experiment_with`] `learning` through the real processes, checks that it
/// learned, pushed weights and evaluated its checkpoint; returns the run directory (kept while
/// its scratch folder lives).
fn short_training_learns(name: &str, learning: &str) -> (Scratch, std::path::PathBuf) {
    let scratch = Scratch::new(name);
    let file = scratch.experiment("e", &experiment_with(6_000, 200, learning));
    let run = scratch.0.join("run");
    let out = train(&file, &run, "8")
        .stdout(Stdio::piped())
        .output()
        .unwrap();
    let log = |name: &str| std::fs::read_to_string(run.join("logs").join(name)).unwrap_or_default();
    assert!(
        out.status.success(),
        "train failed: {}\n{}\nlearner log:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
        log("learner.log")
    );

    // The learner trained as configured (one agent per sample, or all three mixed).
    let group = if learning.contains("vdn") || learning.contains("qmix") {
        3
    } else {
        1
    };
    assert!(
        log("learner.log").contains(&format!("agents_per_sample={group}")),
        "{}",
        log("learner.log")
    );

    // The loss falls: the last quarter of the logged losses against the first.
    let loss: Vec<f64> = scalars(&run, "train/loss")
        .into_iter()
        .map(|x| x.1)
        .collect();
    assert!(loss.len() >= 4, "too few loss points: {loss:?}");
    let quarter = loss.len() / 4;
    let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
    let (early, late) = (mean(&loss[..quarter]), mean(&loss[loss.len() - quarter..]));
    eprintln!("loss, first quarter → last quarter: {early} → {late}");
    assert!(
        late < early,
        "the loss did not fall: {early} → {late} ({loss:?})"
    );

    // New weight versions reached the agents: they acted with them (as their transitions say).
    let acting = scalars(&run, "weights/acting_version");
    let newest = acting.iter().map(|x| x.1).fold(0.0, f64::max);
    assert!(newest > 2.0, "agents acted with versions up to {newest}");
    let pushed = state(&run).weights_version as f64;
    assert!(pushed >= newest);

    // Nothing was dropped unaccounted: sent = received + dropped, and the counts are there.
    let last = |tag| scalars(&run, tag).last().map(|x| x.1).unwrap();
    assert!(last("transitions/received") > 0.0);
    assert!(last("transitions/sent") >= last("transitions/received"));

    // The checkpoint round-trips: the evaluation loaded it into every agent and ran its episodes.
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(RunDir::new(&run).eval_summary()).unwrap())
            .unwrap();
    assert_eq!(eval["episodes"], 8);
    assert_eq!(eval["safety_violations"], 0);
    // The checkpoint keeps Adam's moments, for a resume that continues exactly.
    assert!(run.join("checkpoint/adam.ot").exists());
    assert!(eval["mean_return"].is_number());
    // The learner kept its ratio (a gradient step per 2 environment steps after the first 400):
    // the world waited for it, at most `pace_lead` (32) steps and a round in flight behind.
    let CheckpointState {
        env_steps,
        gradient_steps,
        ..
    } = state(&run);
    assert!(env_steps >= 6_000);
    let due = (env_steps - 400) / 2;
    assert!(
        gradient_steps + 40 >= due,
        "{gradient_steps} gradient steps, {due} due after {env_steps} environment steps"
    );
    (scratch, run)
}

/// A curriculum through the processes: the world widens the arena and raises the targets' band
/// top a level at a time as the policy's own episodes fill each level's window, the learner logs
/// every own episode's side and band top, and the state a resume would continue from is in the
/// run directory. With `advance_at_pct = 0` every full window advances; the negative control
/// (100 %, which random agents never reach) stays on the first level throughout.
#[test]
fn a_curriculum_widens_the_arena_as_the_own_episodes_fill_its_windows() {
    let levels = |name: &str, advance_at_pct: f64| {
        let scratch = Scratch::new(name);
        let curriculum = format!(
            "[learning.curriculum]\nstart_side = 0.6\nstart_band_top = 3.0\nlevels = 2\n\
             advance_at_pct = {advance_at_pct:.1}\nwindow = 4\n"
        );
        let file = scratch.experiment("e", &experiment_with(3_000, 200, &curriculum));
        let run = scratch.0.join("run");
        succeeded(&mut train(&file, &run, "0"));
        let logged = |tag| scalars(&run, tag).into_iter().map(|x| x.1);
        let levels: Vec<(f64, f64)> = logged("episode/arena_side")
            .zip(logged("episode/target_band_top"))
            .collect();
        let state = std::fs::read_to_string(RunDir::new(&run).curriculum()).ok();
        let world_log = std::fs::read_to_string(run.join("logs/world.log")).unwrap_or_default();
        (scratch, levels, state, world_log)
    };
    let (_scratch, widened, state, world_log) = levels("curriculum", 0.0);
    // 4 arenas end their 100-step episodes together, 7 rounds in 3,000 environment steps: the
    // first round (0.6, 3 r) fills level 0's window; the second began before the change and is
    // not counted; the third (0.8, 3.5 r) fills level 1's; the fourth is level 1's too; the rest
    // fly the task (1.0, 4 r).
    let count = |level: (f64, f64)| {
        let near = |a: f64, b: f64| (a - b).abs() < 1e-9;
        widened
            .iter()
            .filter(|&&(side, top)| near(side, level.0) && near(top, level.1))
            .count()
    };
    assert_eq!(
        (count((0.6, 3.0)), count((0.8, 3.5))),
        (8, 8),
        "{widened:?}"
    );
    assert!(count((1.0, 4.0)) >= 4, "{widened:?}");
    assert_eq!(
        count((0.6, 3.0)) + count((0.8, 3.5)) + count((1.0, 4.0)),
        widened.len(),
        "every episode at a level's side and top: {widened:?}"
    );
    assert!(widened.windows(2).all(|w| w[0] <= w[1]), "{widened:?}");
    assert_eq!(
        state.as_deref().map(str::trim),
        Some("level = 2\nepisodes = 8\nreached_at = [4, 8]\nwindow = []"),
        "{world_log}"
    );
    assert!(
        world_log.contains("curriculum: the next level"),
        "{world_log}"
    );

    let (scratch, stayed, _, _) = levels("curriculum-control", 100.0);
    assert!(stayed.len() >= 20, "{stayed:?}");
    assert!(
        stayed
            .iter()
            .all(|&(side, top)| (side - 0.6).abs() < 1e-9 && (top - 3.0).abs() < 1e-9),
        "{stayed:?}"
    );
    // Where it stands is saved all the same: level 0, a full window of its own episodes.
    let state = swarmbridge_experiment::CurriculumState::load(
        &RunDir::new(scratch.0.join("run")).curriculum(),
    )
    .unwrap();
    assert_eq!((state.level, state.window.len()), (0, 4), "{state:?}");
}

/// Learning learns: a short seeded training makes the greedy policy bridge more than the
/// untrained network does, through the processes.
///
/// The setting is approach-a's with the slot heuristic's demonstrations (DQfD with DART noise, as
/// `data/experiments/approach-a-demo.toml`), small enough for the test command: from rewards
/// alone approach-a needs some 200k environment steps to bridge at all here (docs/RESULTS.md),
/// and even with demonstrations the full task's greedy policy takes off only after 100k. So the
/// arena is smaller (side 0.6: the agents start nearer the line between the targets, and a policy
/// part-way to the heuristic's already bridges some steps), and the learner replays its 10,000
/// environment steps after the first 2,000 twice over (a gradient step every half environment
/// step: 20,000 of them). The untrained network is the same experiment stopped at `learning_starts`,
/// before its first gradient step: its checkpoint holds the initial weights of the same seed.
///
/// A seed fixes where a training starts, not where it ends: through the processes the lock's
/// contention and the weights' arrival depend on scheduling. Of ten trainings of this seed, nine
/// ended 16 points or more above the untrained network and one 3.8 points above, under
/// [`LEARNS_MARGIN`] (docs/RESULTS.md, Tests of the learning), so a second training is made when
/// the first falls short, and the test fails only if both do. The same training at a learning
/// rate of 1e-12 (every gradient step taken, each too small to change a float32 weight) bridged
/// 0.12 %, as the untrained network (at 8,000 and at 12,000 steps): that is the gradient step
/// disabled, and then both trainings fail.
#[test]
fn a_short_training_makes_the_greedy_policy_bridge() {
    let untrained = greedy_coverage_after("learns-untrained", LEARNS_STARTS);
    let mut trained = Vec::new();
    for attempt in 1..=2 {
        let coverage = greedy_coverage_after(&format!("learns-{attempt}"), 12_000);
        eprintln!(
            "greedy coverage: training {attempt} {coverage:.2} %, untrained {untrained:.2} %"
        );
        if coverage > untrained + LEARNS_MARGIN {
            return;
        }
        trained.push(coverage);
    }
    panic!(
        "neither training's policy bridges {LEARNS_MARGIN} points more than the untrained \
         network's {untrained:.2} %: {trained:.2?} %"
    );
}

/// Coverage points a training must add to the untrained network's to have learned.
const LEARNS_MARGIN: f64 = 5.0;

/// Environment steps before the first gradient step of [`greedy_coverage_after`]'s trainings.
const LEARNS_STARTS: u64 = 2_000;

/// Greedy evaluation coverage (%, 32 episodes) after a seeded training of `env_steps`.
fn greedy_coverage_after(name: &str, env_steps: u64) -> f64 {
    let scratch = Scratch::new(name);
    let toml = format!(
        "name = \"e2e-learns\"\npolicy = \"learned\"\n[run]\narenas = 8\nseed = 5\n\
         [task]\narena_side = 0.6\n\
         [learning]\nenv_steps = {env_steps}\nlearning_starts = {LEARNS_STARTS}\nbatch_size = 16\n\
         burn_in = 2\ntrain_steps = 8\nn_step = 2\ngamma = 0.9\n\
         env_steps_per_gradient_step = 0.5\ntarget_update = 200\nweights_every = 20\n\
         checkpoint_every = 1000\nreplay_capacity = 20000\nepsilon_start = 0.5\n\
         epsilon_end = 0.05\nlearning_rate = 1e-3\nseed = 11\ndemonstration_episodes = 0.5\n\
         demonstration_noise = 0.3\nlarge_margin_weight = 1.0\n"
    );
    let file = scratch.experiment("e", &toml);
    let run = scratch.0.join("run");
    succeeded(train(&file, &run, "32").stdout(Stdio::piped()));
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(RunDir::new(&run).eval_summary()).unwrap())
            .unwrap();
    assert_eq!(eval["safety_violations"], 0);
    eval["coverage_mean"].as_f64().unwrap()
}

fn learner_pid(run: &Path) -> Option<u32> {
    let out = Command::new("pgrep")
        .args(["-f", &format!("sb-learner.*{}", run.display())])
        .output()
        .ok()?;
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .next()?
        .trim()
        .parse()
        .ok()
}

/// Waits for a checkpoint of at least `gradient_steps`; returns its gradient steps.
fn checkpoint_after(run: &Path, gradient_steps: u64) -> u64 {
    let deadline = Instant::now() + Duration::from_secs(300);
    loop {
        assert!(Instant::now() < deadline, "no checkpoint in time");
        if let Ok(state) = checkpoint::load_state(&RunDir::new(run).checkpoint())
            && state.gradient_steps >= gradient_steps
        {
            return state.gradient_steps;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Sends `signal` (`-KILL`, `-STOP`, …) to the learner of the training in `run`.
fn signal_learner(run: &Path, signal: &str) {
    let pid = learner_pid(run).expect("the learner is running");
    assert!(
        Command::new("kill")
            .args([signal, &pid.to_string()])
            .status()
            .unwrap()
            .success(),
        "kill {signal} {pid}"
    );
}

/// A learner frozen (SIGSTOP) for four leases: the other processes drop it, the world runs on
/// unpaced meanwhile and the transitions of those steps are lost. Thawed, the learner must still
/// take the training to its end. Counting only the transitions that reached it, it would wait
/// for steps the world had run but whose data never came, while its own pace held the world:
/// both waited for good. It counts what the held world says it ran as well.
#[test]
fn a_learner_frozen_beyond_its_lease_still_finishes_the_training() {
    let scratch = Scratch::new("frozen-learner");
    // Long enough that the world, unpaced while the learner is gone, cannot finish it meanwhile.
    let file = scratch.experiment("e", &experiment_with(10_000, 100, ""));
    let run = scratch.0.join("run");
    let mut training = train_in_background(&file, &run);
    checkpoint_after(&run, 100);
    signal_learner(&run, "-STOP");
    std::thread::sleep(Duration::from_secs(2));
    signal_learner(&run, "-CONT");

    let deadline = Instant::now() + Duration::from_secs(600);
    let status = loop {
        if let Some(status) = training.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            let _ = training.kill();
            panic!(
                "the training never finished after the thaw\n{}",
                std::fs::read_to_string(run.join("logs/learner.log")).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let learner_log = std::fs::read_to_string(run.join("logs/learner.log")).unwrap_or_default();
    assert!(status.success(), "{learner_log}");
    assert!(state(&run).env_steps >= 10_000, "{learner_log}");
    let dropped = scalars(&run, "transitions/dropped");
    assert!(
        dropped.last().is_some_and(|&(_, d)| d > 0.0),
        "the freeze lost no transitions, so this tested nothing: {dropped:?}"
    );
}

#[test]
fn a_killed_learner_resumes_from_its_last_checkpoint() {
    killed_learner_resumes("resume", "");
}

/// The same with QMIX: the resumed learner continues with the checkpoint's mixer (it refuses to
/// start without one).
#[test]
fn a_killed_qmix_learner_resumes_with_its_mixer() {
    killed_learner_resumes("resume-qmix", "mixing = \"qmix\"\nmixer_embed = 8\n");
}

fn killed_learner_resumes(name: &str, learning: &str) {
    let scratch = Scratch::new(name);
    let file = scratch.experiment("e", &experiment_with(8_000, 100, learning));
    let run = scratch.0.join("run");
    let mut training = train_in_background(&file, &run);

    // Wait for a second checkpoint, then kill the learner.
    let checkpointed = checkpoint_after(&run, 200);
    signal_learner(&run, "-KILL");
    let status = training.wait().unwrap();
    assert!(
        !status.success(),
        "the launcher reports the learner's death"
    );
    let at_kill = state(&run).gradient_steps;
    assert!(at_kill >= checkpointed);
    assert!(at_kill < 8_000 / 2, "killed before the end");

    let out = swarmbridge(&[
        "train",
        "--resume",
        run.to_str().unwrap(),
        "--eval-episodes",
        "0",
        "--lease-ms",
        "500",
    ])
    .output()
    .unwrap();
    let learner_log = std::fs::read_to_string(run.join("logs/learner.log")).unwrap_or_default();
    assert!(
        out.status.success(),
        "resume failed: {}\n{learner_log}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        learner_log.contains("resumed from the checkpoint")
            && learner_log.contains(&format!("gradient_steps={at_kill}"))
            && learner_log.contains("session=2"),
        "{learner_log}"
    );
    // The second session meets new episodes, not the first session's again.
    let world_log = std::fs::read_to_string(run.join("logs/world.log")).unwrap_or_default();
    assert!(
        world_log.contains(&format!("first_episode={}", 1 << 24)),
        "{world_log}"
    );
    let s = state(&run);
    assert!(s.env_steps >= 8_000, "{s:?}");
    assert!(s.gradient_steps > at_kill, "{s:?}");
    // The resumed session's metrics continue the same file, at later steps.
    let steps: Vec<u64> = scalars(&run, "train/gradient_steps")
        .iter()
        .map(|x| x.0)
        .collect();
    assert!(
        steps.windows(2).filter(|w| w[1] < w[0]).count() <= 1,
        "{steps:?}"
    );
}
