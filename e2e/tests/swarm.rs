//! The swarm through the real binaries: `swarmbridge run` spawning a world and N agents.

#![allow(clippy::unwrap_used)]

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use swarmbridge_e2e::{Scratch, bin_dir, succeeded};

fn run(scratch: &Scratch, experiment: &str) -> serde_json::Value {
    run_with(scratch, experiment, &[])
}

/// `swarmbridge run` on `experiment` with `extra` arguments; its JSON summary.
fn run_with(scratch: &Scratch, experiment: &str, extra: &[&std::ffi::OsStr]) -> serde_json::Value {
    let file = scratch.experiment("e", experiment);
    let json = scratch.0.join("summary.json");
    let out = Command::new(bin_dir().join("swarmbridge"))
        .args(["run", "--lease-ms", "500", "--experiment"])
        .arg(&file)
        .args(extra)
        .arg("--json")
        .arg(&json)
        .arg("--log-dir")
        .arg(scratch.0.join("logs"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "swarmbridge run failed: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        scratch.log("world")
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("episode") && stdout.contains("coverage"),
        "{stdout}"
    );
    serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap()
}

fn experiment(agents: usize, filter: bool, policy: &str, arenas: usize, episodes: usize) -> String {
    format!(
        "name = \"e2e\"\npolicy = \"{policy}\"\n[run]\narenas = {arenas}\nepisodes = {episodes}\nreply_timeout_ms = 5000\n\
         [task]\nagents = {agents}\n[task.filter]\nenabled = {filter}\n"
    )
}

fn check_fields(v: &serde_json::Value, episodes: u64) {
    for field in [
        "coverage_mean",
        "coverage_std",
        "interventions_mean",
        "interventions_std",
        "min_distance_m",
        "decision_steps_per_s",
    ] {
        assert!(v[field].as_f64().is_some(), "{field} missing in {v}");
    }
    assert_eq!(v["episodes"].as_u64(), Some(episodes));
}

#[test]
fn three_agents_with_the_filter_never_violate_safety_and_the_filter_acts() {
    let scratch = Scratch::new("n3-on");
    let v = run(&scratch, &experiment(3, true, "random", 4, 24));
    check_fields(&v, 24);
    assert_eq!(v["safety_violations"].as_u64(), Some(0), "{v}");
    assert_eq!(v["collisions"].as_u64(), Some(0));
    assert!(
        v["interventions_mean"].as_f64().unwrap() > 0.0,
        "the filter never acted: {v}"
    );
    assert!(v["min_distance_m"].as_f64().unwrap() >= 0.3);
}

#[test]
fn five_agents_with_the_filter_never_violate_safety_and_the_filter_acts() {
    let scratch = Scratch::new("n5-on");
    let v = run(&scratch, &experiment(5, true, "random", 4, 16));
    check_fields(&v, 16);
    assert_eq!(v["safety_violations"].as_u64(), Some(0), "{v}");
    assert!(
        v["interventions_mean"].as_f64().unwrap() > 0.0,
        "the filter never acted: {v}"
    );
}

/// Ten agents, eleven processes on this machine's two cores: a short run, then the same run
/// without the filter as the negative control (the audit must see what the filter prevents).
#[test]
fn ten_agents_with_the_filter_never_violate_safety_and_without_it_do() {
    let short = |filter| {
        experiment(10, filter, "random", 2, 4).replace("[task]\n", "[task]\nepisode_steps = 40\n")
    };
    let scratch = Scratch::new("n10-on");
    let v = run(&scratch, &short(true));
    check_fields(&v, 4);
    assert_eq!(v["safety_violations"].as_u64(), Some(0), "{v}");
    assert_eq!(v["collisions"].as_u64(), Some(0), "{v}");
    assert!(
        v["interventions_mean"].as_f64().unwrap() > 0.0,
        "the filter never acted: {v}"
    );
    let scratch = Scratch::new("n10-off");
    let v = run(&scratch, &short(false));
    check_fields(&v, 4);
    assert!(v["safety_violations"].as_u64().unwrap() > 0, "{v}");
}

#[test]
fn without_the_filter_the_audit_sees_violations() {
    for agents in [3, 5] {
        let scratch = Scratch::new(&format!("n{agents}-off"));
        let v = run(&scratch, &experiment(agents, false, "random", 4, 16));
        check_fields(&v, 16);
        assert!(
            v["safety_violations"].as_u64().unwrap() > 0,
            "N = {agents}: {v}"
        );
        assert_eq!(v["interventions_mean"].as_f64(), Some(0.0));
    }
}

/// A run recorded after every integration step and audited again by `swarmbridge audit`: per
/// episode, the same violations, minimum distance (to the bit) and coverage as the world's own
/// reports; and one track plot per episode.
#[test]
fn a_recorded_run_audits_again_to_the_worlds_own_figures() {
    let scratch = Scratch::new("record");
    let recording = scratch.0.join("run.jsonl");
    // Without the filter, so that there are violations to agree on.
    let v = run_with(
        &scratch,
        "name = \"rec\"\npolicy = \"random\"\n[run]\narenas = 2\nepisodes = 4\n\
         [task]\nagents = 3\nepisode_steps = 40\n[task.filter]\nenabled = false\n",
        &[
            "--record".as_ref(),
            recording.as_os_str(),
            "--record-every".as_ref(),
            "integration".as_ref(),
        ],
    );
    let (json, plots) = (scratch.0.join("audit.json"), scratch.0.join("plots"));
    succeeded(
        Command::new(bin_dir().join("swarmbridge"))
            .arg("audit")
            .arg(&recording)
            .arg("--json")
            .arg(&json)
            .arg("--plot")
            .arg(&plots),
    );
    let audit: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    let audited = audit["episodes"].as_array().unwrap();
    let reported = v["per_episode"].as_array().unwrap();
    assert_eq!(audited.len(), 4);
    assert_eq!(reported.len(), 4);
    for r in reported {
        let a = audited
            .iter()
            .find(|a| a["arena"] == r["arena"] && a["episode"] == r["episode"])
            .unwrap_or_else(|| panic!("episode {r} not in the recording"));
        let totals = &a["audit"];
        let violations: u64 = ["set_conflicts", "collisions", "outside_outer"]
            .iter()
            .map(|k| totals[k].as_u64().unwrap())
            .sum();
        assert_eq!(Some(violations), r["safety_violations"].as_u64(), "{a} {r}");
        assert_eq!(totals["collisions"], r["collisions"], "{a} {r}");
        assert_eq!(totals["min_distance_m"], r["min_distance_m"], "{a} {r}");
        let coverage =
            (a["coverage_pct"].as_f64().unwrap() - r["coverage"].as_f64().unwrap()).abs();
        assert!(coverage < 1e-9, "{a} {r}");
        assert_eq!(a["decision_steps"].as_u64(), Some(40));
        assert_eq!(a["frames"], totals["integration_steps"]);
    }
    assert_eq!(audit["safety_violations"], v["safety_violations"]);
    assert!(v["safety_violations"].as_u64().unwrap() > 0, "{v}");
    assert_eq!(std::fs::read_dir(&plots).unwrap().count(), 4);
    assert!(
        std::fs::read_to_string(plots.join("arena1-episode1.svg"))
            .unwrap()
            .contains("<svg")
    );
}

#[test]
fn a_bad_experiment_is_refused_with_exit_code_2_before_anything_spawns() {
    let scratch = Scratch::new("bad");
    let file = scratch.experiment("e", "[task]\nagents = 0\n");
    let out = Command::new(bin_dir().join("swarmbridge"))
        .args(["run", "--experiment"])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("agents"));
}

#[test]
fn the_real_time_clock_keeps_the_swarm_safe() {
    let scratch = Scratch::new("realtime");
    // 20× real time: ten 6 s decision steps take 3 s of wall clock per episode.
    let v = run(
        &scratch,
        "name = \"rt\"\npolicy = \"slot\"\n[run]\nclock = \"realtime\"\nrealtime_speed = 20.0\narenas = 2\n\
         episodes = 2\n[task]\nagents = 3\nepisode_steps = 10\n",
    );
    check_fields(&v, 2);
    assert_eq!(v["safety_violations"].as_u64(), Some(0), "{v}");
}

/// Processes of the swarm that launcher `pid` spawned: their `--run` name starts `run<pid>x`.
fn children_of(pid: u32) -> Vec<String> {
    let out = Command::new("pgrep")
        .args(["-a", "-f", &format!("sb-.* --run run{pid}x")])
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::to_owned)
        .collect()
}

/// A launcher process, and its swarm's processes killed if the test fails before they are gone.
struct Launcher(std::process::Child);

impl Launcher {
    fn signal(&self, sig: &str) -> bool {
        Command::new("kill")
            .args([sig, &self.0.id().to_string()])
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    }
}

impl Drop for Launcher {
    fn drop(&mut self) {
        if self.signal("-TERM") {
            let _ = self.0.wait();
        }
        for left in children_of(self.0.id()) {
            if let Some(pid) = left.split_whitespace().next() {
                let _ = Command::new("kill").args(["-KILL", pid]).status();
            }
        }
    }
}

/// `ZENOH_RUNTIME` in the environment of process `pid`, if set.
fn zenoh_runtime_of(pid: &str) -> Option<String> {
    let environ = std::fs::read(format!("/proc/{pid}/environ")).ok()?;
    let prefix = format!("{}=", swarmbridge_bus::ZENOH_RUNTIME_ENV);
    environ
        .split(|&b| b == 0)
        .filter_map(|entry| std::str::from_utf8(entry).ok())
        .find_map(|entry| entry.strip_prefix(&prefix).map(str::to_owned))
}

/// What one stopped launcher left: its exit status, its stderr, and the `ZENOH_RUNTIME` its
/// world and agents ran with.
struct Stopped {
    status: std::process::ExitStatus,
    stderr: String,
    runtimes: Vec<Option<String>>,
}

/// Starts `swarmbridge run` on far more episodes than the test waits for (with `ZENOH_RUNTIME`
/// in its environment set to `runtime`, or removed), sends the launcher `sig` once its world and
/// three agents run, and returns what it left after every child has gone as well.
fn stop_the_launcher_with(name: &str, sig: &str, runtime: Option<&str>) -> Stopped {
    let scratch = Scratch::new(name);
    let file = scratch.experiment("e", &experiment(3, true, "random", 2, 100_000));
    let mut command = Command::new(bin_dir().join("swarmbridge"));
    match runtime {
        Some(value) => command.env(swarmbridge_bus::ZENOH_RUNTIME_ENV, value),
        None => command.env_remove(swarmbridge_bus::ZENOH_RUNTIME_ENV),
    };
    let mut launcher = Launcher(
        command
            .args(["run", "--lease-ms", "500", "--experiment"])
            .arg(&file)
            .arg("--log-dir")
            .arg(scratch.0.join("logs"))
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let pid = launcher.0.id();
    let deadline = Instant::now() + Duration::from_secs(120);
    while children_of(pid).len() < 4 {
        assert!(Instant::now() < deadline, "the swarm never started");
        std::thread::sleep(Duration::from_millis(100));
    }
    let runtimes = children_of(pid)
        .iter()
        .filter_map(|line| line.split_whitespace().next())
        .map(zenoh_runtime_of)
        .collect();
    assert!(launcher.signal(sig));
    // Read to the end before waiting, as `wait_with_output` would: a full pipe would block it.
    let mut stderr = String::new();
    if let Some(mut pipe) = launcher.0.stderr.take() {
        std::io::Read::read_to_string(&mut pipe, &mut stderr).unwrap();
    }
    let status = launcher.0.wait().unwrap();
    // After SIGTERM the launcher waits for its children (killing stragglers after its grace
    // period), and a straggler's SIGKILL may land just after it exits; after SIGKILL the
    // children leave on their own when their stdin closes. Hence a wait in both cases.
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let left = children_of(pid);
        if left.is_empty() {
            break;
        }
        assert!(Instant::now() < deadline, "left running: {left:?}");
        std::thread::sleep(Duration::from_millis(100));
    }
    Stopped {
        status,
        stderr,
        runtimes,
    }
}

/// Also: the world and agents a launcher spawns get one Zenoh receive worker.
#[test]
fn a_terminated_launcher_stops_its_swarm() {
    let stopped = stop_the_launcher_with("sigterm", "-TERM", None);
    assert!(!stopped.status.success(), "a stopped run is not a success");
    assert!(stopped.stderr.contains("SIGTERM"), "{}", stopped.stderr);
    let shipped = Some(swarmbridge_bus::SWARM_ZENOH_RUNTIME.to_owned());
    assert_eq!(stopped.runtimes, vec![shipped; 4]);
}

/// Also: a `ZENOH_RUNTIME` of the launcher's own environment is what its swarm runs with (the
/// control of the test above: the children's environment is read, not assumed).
#[test]
fn a_killed_launcher_takes_its_swarm_with_it() {
    use std::os::unix::process::ExitStatusExt;
    let own = "(rx: (worker_threads: 2))";
    let stopped = stop_the_launcher_with("sigkill", "-KILL", Some(own));
    assert_eq!(stopped.status.signal(), Some(9), "{}", stopped.status);
    assert_eq!(stopped.runtimes, vec![Some(own.to_owned()); 4]);
}
