//! Seeing the swarm through the real binaries: an MCAP recording read back by an independent
//! reader against the JSON-lines recording of the same run, the live view served to a WebSocket
//! client while the swarm runs, and `swarmbridge frames` drawing a recorded episode.
//!
//! The readers are Python's (`scripts/check_mcap.py` with the `mcap` package,
//! `scripts/foxglove_client.py` with `websockets`), from `SWARMBRIDGE_PYTHON`, which
//! `scripts/setup.sh` installs and exports; these tests fail rather than skip without it.

#![allow(clippy::unwrap_used)]

use std::ffi::OsStr;
use std::path::Path;
use std::process::{Command, Output, Stdio};

use swarmbridge_e2e::{Scratch, bin_dir};

/// Runs `scripts/<script>` with `SWARMBRIDGE_PYTHON`; its output.
fn python(script: &str, args: &[&OsStr]) -> Output {
    let python = std::env::var_os("SWARMBRIDGE_PYTHON").unwrap_or_else(|| {
        panic!(
            "SWARMBRIDGE_PYTHON is not set: source scripts/setup.sh first (`. scripts/setup.sh`), \
             which installs the mcap and websockets packages and exports it"
        )
    });
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scripts")
        .join(script);
    Command::new(&python)
        .arg(&path)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python:?} {}: {e}", path.display()))
}

/// The JSON report a script printed.
fn report(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "bad report ({e}): {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// `swarmbridge run` on `experiment` with `extra` arguments, as a command.
fn run_command(scratch: &Scratch, experiment: &str, extra: &[&OsStr]) -> Command {
    let file = scratch.experiment("e", experiment);
    let mut command = Command::new(bin_dir().join("swarmbridge"));
    command
        .args(["run", "--lease-ms", "500", "--experiment"])
        .arg(&file)
        .args(extra)
        .arg("--log-dir")
        .arg(scratch.0.join("logs"));
    command
}

fn assert_ran(out: &Output, scratch: &Scratch) {
    assert!(
        out.status.success(),
        "swarmbridge run failed: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        scratch.log("world")
    );
}

/// The slot heuristic: its agents bridge and the filter blocks them, so every channel has
/// messages to agree on.
const SLOT: &str = "name = \"viz\"\npolicy = \"slot\"\n[run]\narenas = 2\nepisodes = 4\n\
                    reply_timeout_ms = 5000\n[task]\nagents = 3\nepisode_steps = 25\n";

#[test]
fn an_mcap_recording_holds_the_json_lines_of_the_same_run_to_an_independent_reader() {
    let scratch = Scratch::new("mcap");
    let (jsonl, mcap) = (scratch.0.join("run.jsonl"), scratch.0.join("run.mcap"));
    let out = run_command(
        &scratch,
        SLOT,
        &[
            "--record".as_ref(),
            jsonl.as_os_str(),
            "--record".as_ref(),
            mcap.as_os_str(),
            "--record-every".as_ref(),
            "integration".as_ref(),
        ],
    )
    .output()
    .unwrap();
    assert_ran(&out, &scratch);

    let checked = python("check_mcap.py", &[jsonl.as_os_str(), mcap.as_os_str()]);
    let r = report(&checked);
    assert!(checked.status.success(), "{r:#}");
    assert_eq!(r["errors"], serde_json::json!([]));
    let topics = r["topics"].as_object().unwrap();
    for arena in 0..2 {
        for (name, schema) in [
            ("scene", "foxglove.SceneUpdate"),
            ("scalars", "swarmbridge.Scalars"),
        ] {
            let t = &topics[&format!("/arena{arena}/{name}")];
            assert_eq!(t["schema"], schema, "{t}");
            assert!(t["messages"].as_u64().unwrap() > 0, "{t}");
        }
        // 2 episodes of 25 decision steps of 120 integration steps each.
        assert_eq!(
            topics[&format!("/arena{arena}/scene")]["messages"],
            2 * 25 * 120
        );
        assert_eq!(
            topics[&format!("/arena{arena}/scalars")]["messages"],
            2 * 25
        );
    }
    let blocks: u64 = topics
        .iter()
        .filter(|(t, _)| t.ends_with("/filter_blocks"))
        .map(|(_, t)| t["messages"].as_u64().unwrap())
        .sum();
    assert!(blocks > 0, "the slot heuristic is blocked at times: {r:#}");

    // The negative control: the same MCAP file against JSON lines missing one frame.
    let text = std::fs::read_to_string(&jsonl).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.remove(lines.len() / 2);
    let short = scratch.0.join("short.jsonl");
    std::fs::write(&short, lines.join("\n") + "\n").unwrap();
    let checked = python("check_mcap.py", &[short.as_os_str(), mcap.as_os_str()]);
    let r = report(&checked);
    assert!(!checked.status.success(), "{r:#}");
    assert!(r["errors"].to_string().contains("scene"), "{r:#}");

    // The same recording drawn by `swarmbridge frames`, and a step it does not have refused.
    let svg = scratch.0.join("frames.svg");
    let frames = |steps: &str| {
        Command::new(bin_dir().join("swarmbridge"))
            .arg("frames")
            .arg(&jsonl)
            .args(["--arena", "1", "--episode", "1", "--steps", steps, "--out"])
            .arg(&svg)
            .output()
            .unwrap()
    };
    let out = frames("0,12,24");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let drawn = std::fs::read_to_string(&svg).unwrap();
    assert!(
        drawn.starts_with("<svg") && drawn.contains("episode 1"),
        "{drawn:.200}"
    );
    assert_eq!(drawn.matches(">step ").count(), 3);
    let out = frames("3,25");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("[25]"));
}

/// A port nobody listens on now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn the_live_view_serves_every_channel_to_a_websocket_client_while_the_swarm_runs() {
    let scratch = Scratch::new("live");
    let addr = format!("127.0.0.1:{}", free_port());
    // Real time, 10 simulated seconds per second: one decision step every 0.6 s, 18 s in all.
    let experiment = "name = \"live\"\npolicy = \"slot\"\n[run]\narenas = 1\nepisodes = 3\n\
                      clock = \"realtime\"\nrealtime_speed = 10.0\n\
                      [task]\nagents = 3\nepisode_steps = 10\n";
    let swarm = run_command(
        &scratch,
        experiment,
        &[
            "--foxglove".as_ref(),
            addr.as_ref(),
            "--record-every".as_ref(),
            "integration".as_ref(),
        ],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let url = format!("ws://{addr}");
    let client = python(
        "foxglove_client.py",
        &[
            url.as_ref(),
            "--messages".as_ref(),
            "3".as_ref(),
            "--timeout".as_ref(),
            "60".as_ref(),
        ],
    );
    let out = swarm.wait_with_output().unwrap();
    assert_ran(&out, &scratch);
    let r = report(&client);
    assert!(
        client.status.success(),
        "{r:#}\n{}",
        String::from_utf8_lossy(&client.stderr)
    );
    assert_eq!(r["subprotocol"], "foxglove.sdk.v1");
    let advertised = r["advertised"].as_object().unwrap();
    let topics: Vec<&str> = advertised.keys().map(String::as_str).collect();
    assert_eq!(
        topics,
        ["/arena0/filter_blocks", "/arena0/scalars", "/arena0/scene"]
    );
    assert_eq!(
        advertised["/arena0/scene"]["schema"],
        "foxglove.SceneUpdate"
    );
    assert_eq!(
        advertised["/arena0/filter_blocks"]["schema"],
        "foxglove.Event"
    );
    assert_eq!(advertised["/arena0/scalars"]["encoding"], "json");
    for topic in ["/arena0/scene", "/arena0/scalars"] {
        assert!(r["received"][topic].as_u64().unwrap() >= 3, "{r:#}");
    }
    // Simulated time: the scene's log times advance by whole integration steps of 50 ms.
    let (first, last) = (
        r["first_log_time"]["/arena0/scene"].as_u64().unwrap(),
        r["last_log_time"]["/arena0/scene"].as_u64().unwrap(),
    );
    assert!(
        last > first && (last - first) % 50_000_000 == 0,
        "{first} {last}"
    );
    assert!(
        last < 3 * 60 * 1_000_000_000,
        "within the run's 180 simulated seconds: {last}"
    );
}
