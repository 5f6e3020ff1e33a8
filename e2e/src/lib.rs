//! Support for the end-to-end tests: where the binaries are, and experiment files made per test.
//!
//! The binaries are the workspace's own `sb-world`, `sb-agent` and `swarmbridge`, in the same
//! target directory as the test executables. `cargo test` builds only the binaries of the package
//! under test, so `scripts/test.sh` runs `cargo build --workspace --bins` first.

use std::path::PathBuf;

use swarmbridge_launch::swarm::{Security, SwarmSpec};

/// The target directory's profile folder (`target/debug`), from the test executable's path
/// (`target/debug/deps/<test>`).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    let dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .map(PathBuf::from)
        .unwrap_or_default();
    for bin in ["sb-world", "sb-agent", "swarmbridge"] {
        assert!(
            dir.join(bin).exists(),
            "{bin} is not built in {}: run `cargo build --workspace --bins` first (scripts/test.sh does)",
            dir.display()
        );
    }
    dir
}

/// A scratch folder for one test, removed when dropped.
pub struct Scratch(pub PathBuf);

impl Scratch {
    /// A new, empty folder named after the test.
    pub fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("sb-e2e-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("creating {}: {e}", dir.display()));
        Self(dir)
    }

    /// Writes an experiment file into the folder and returns its path.
    pub fn experiment(&self, name: &str, toml: &str) -> PathBuf {
        let path = self.0.join(format!("{name}.toml"));
        std::fs::write(&path, toml).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
        path
    }

    /// A swarm spec for an experiment file in this folder.
    pub fn spec(&self, experiment: PathBuf, agents: usize) -> SwarmSpec {
        SwarmSpec {
            experiment: Some(experiment),
            episodes: None,
            agents,
            log_dir: self.0.join("logs"),
            // The launcher's default: a shorter lease drops live processes on a loaded machine
            // (a process held off the cores for half a second misses its keep-alives).
            lease_ms: 1000,
            bin_dir: bin_dir(),
            world_args: Vec::new(),
            agent_args: Vec::new(),
            learner: None,
            security: Security::default(),
        }
    }

    /// The text of a launched process's log (`world`, `agent0`, …), in `logs/`.
    pub fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.0.join("logs").join(format!("{name}.log"))).unwrap_or_default()
    }

    /// The text of a hand-started process's log (`world`, `agent0`, …), in the folder itself.
    pub fn log_file(&self, name: &str) -> String {
        std::fs::read_to_string(self.0.join(format!("{name}.log"))).unwrap_or_default()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// Runs `command` to its end and returns its output, failing the test with its stdout and stderr
/// if it did not succeed.
pub fn succeeded(command: &mut std::process::Command) -> std::process::Output {
    let out = command
        .output()
        .unwrap_or_else(|e| panic!("running {command:?}: {e}"));
    assert!(
        out.status.success(),
        "{command:?} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}
