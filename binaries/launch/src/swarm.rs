//! Spawning and supervising a swarm on this machine: one world, N agents and (for training) a
//! learner as OS processes over Zenoh on loopback, with the launcher as the seed every process
//! connects to.
//!
//! A swarm is secured unless told otherwise ([`Security`]): mutual TLS (Zenoh's QUIC) on every link with
//! certificates from the swarm's own CA, made afresh for it, and Zenoh access control that lets
//! each process put only on the keys its role owns (`swarmbridge_trust`).

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::Mutex;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use swarmbridge_bus::{Bus, BusConfig, free_loopback_port, free_loopback_udp_port};
use swarmbridge_dashboard::RunSummary;
use swarmbridge_protocol::keys::{Keys, Role};
use swarmbridge_protocol::lock::AgentId;
use swarmbridge_protocol::swarm::{Control, EpisodeReport, Report};
use swarmbridge_trust::{Credentials, Deployment, Identity, config_file};
use tokio::process::{Child, ChildStdin, Command};
use tokio::signal::unix::{SignalKind, signal};
use tokio::sync::{mpsc, watch};

/// What to spawn.
#[derive(Debug, Clone)]
pub struct SwarmSpec {
    /// Experiment file passed to every process (`None`: their built-in default).
    pub experiment: Option<PathBuf>,
    /// Override of the experiment's episode count.
    pub episodes: Option<usize>,
    /// Number of agents (must match the experiment).
    pub agents: usize,
    /// Where the children's logs go.
    pub log_dir: PathBuf,
    /// Transport lease passed to every process, ms.
    pub lease_ms: u64,
    /// Where `sb-world` and `sb-agent` are (see [`bin_dir`]).
    pub bin_dir: PathBuf,
    /// Extra arguments of the world (`--record FILE`).
    pub world_args: Vec<String>,
    /// Extra arguments of every agent (`--checkpoint DIR` for evaluation).
    pub agent_args: Vec<String>,
    /// Spawn a learner too (training).
    pub learner: Option<LearnerSpec>,
    /// How the swarm's links are secured.
    pub security: Security,
}

/// How a swarm's Zenoh links are secured.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum Security {
    /// Credentials made for this swarm alone (in its log directory), mutual TLS and access
    /// control on every link.
    #[default]
    Fresh,
    /// Credentials made by `swarmbridge certs` (in this directory), mutual TLS and access
    /// control on every link: for tools and tests that must hold a member's identity.
    Credentials(PathBuf),
    /// Plain TCP without identities or access control: any process that reaches the swarm can
    /// speak for any of its members. For measurements against the secured swarm only.
    Insecure,
}

/// The learner of a training swarm.
#[derive(Debug, Clone)]
pub struct LearnerSpec {
    /// Its run directory (checkpoints, dashboards).
    pub run_dir: PathBuf,
    /// Continue from the run directory's checkpoint.
    pub resume: bool,
}

impl SwarmSpec {
    /// A world and `agents` agents running `experiment`, logging into `log_dir`, with the sibling
    /// binaries of this executable.
    pub fn new(experiment: Option<PathBuf>, agents: usize, log_dir: PathBuf) -> Result<Self> {
        Ok(Self {
            experiment,
            episodes: None,
            agents,
            log_dir,
            lease_ms: 1000,
            bin_dir: bin_dir()?,
            world_args: Vec::new(),
            agent_args: Vec::new(),
            learner: None,
            security: Security::default(),
        })
    }
}

/// A running swarm.
pub struct Swarm {
    /// The run name (key prefix).
    pub keys: Keys,
    /// The endpoint the launcher listens on, which every process of the swarm connects to.
    pub seed: String,
    /// The launcher's own session, the seed of the swarm.
    pub bus: Bus,
    /// Episode reports and the final `Done`.
    pub reports: swarmbridge_bus::Inbox<Report>,
    exits: mpsc::UnboundedReceiver<(String, std::io::Result<std::process::ExitStatus>)>,
    /// Every child's exit has been received.
    children_gone: bool,
    /// Process ids by name (`world`, `agent 0`, …, `learner`).
    pids: Vec<(String, u32)>,
    /// SIGINT or SIGTERM to the launcher, latched ([`stop_signals`]). A signal's default action
    /// skips destructors, so the children would only see their stdin close and leave abruptly;
    /// [`Swarm::next`] turns either into an error instead, and its callers shut the swarm down in
    /// order (the learner's last checkpoint, the children's own exit).
    stop: watch::Receiver<Option<StopSignal>>,
    /// The write ends of the children's stdin (they run with `--exit-with-stdin`). Never written:
    /// held so that the kernel closes them when the launcher dies however it dies, SIGKILL
    /// included, and the children then leave instead of running on as orphans.
    _lifelines: Vec<ChildStdin>,
    /// Where the children's logs are.
    pub log_dir: PathBuf,
    /// The world's `Done` has been returned by [`Swarm::next`] (from the bus or its result file).
    done_seen: bool,
    /// An event [`Swarm::next`] returns before waiting for another.
    pending: Option<SwarmEvent>,
}

/// The world's result file in a launched swarm's log directory ([`Swarm::world_result`]).
const WORLD_RESULT: &str = "world-result.json";

/// The learner's name among the children.
pub const LEARNER: &str = "learner";
/// The world's name among the children.
pub const WORLD: &str = "world";

/// An event of a running swarm.
pub enum SwarmEvent {
    /// Episodes finished.
    Episodes(Vec<EpisodeReport>),
    /// The world reports every episode done: its last report over the bus, or, when that was
    /// lost, its result file once it exited cleanly.
    Done {
        /// Its measured rate.
        decision_steps_per_s: f64,
        /// The messages it refused (their key named a sender they cannot have come from).
        refused: u64,
    },
    /// A child process exited.
    Exited {
        /// `world`, `agent 0`, …
        name: String,
        /// How, in words (exit code, signal).
        how: String,
        /// It exited with code 0.
        success: bool,
    },
}

/// How the launcher and each child join the swarm's Zenoh network.
struct Links {
    /// Where the launcher listens and every child connects.
    seed: String,
    /// The launcher's own session.
    launcher: BusConfig,
    /// Secured: the folder of every identity's Zenoh configuration file.
    configs: Option<PathBuf>,
    lease_ms: u64,
}

impl Links {
    fn new(spec: &SwarmSpec) -> Result<Self> {
        let credentials = match &spec.security {
            Security::Insecure => {
                let port = free_loopback_port().context("finding a free loopback port")?;
                let seed = format!("tcp/127.0.0.1:{port}");
                return Ok(Self {
                    launcher: BusConfig {
                        listen: Some(vec![seed.clone()]),
                        lease_ms: Some(spec.lease_ms),
                        ..BusConfig::default()
                    },
                    seed,
                    configs: None,
                    lease_ms: spec.lease_ms,
                });
            }
            Security::Fresh => {
                let agents = usize::max(spec.agents, 1);
                Credentials::generate(
                    &spec.log_dir.join("credentials"),
                    &Identity::all(agents),
                    &[],
                )
                .context("making the swarm's credentials")?
            }
            Security::Credentials(dir) => Credentials::open(dir)?,
        };
        let port = free_loopback_udp_port().context("finding a free loopback port")?;
        let deployment = Deployment::loopback(Identity::Role(Role::Launcher), port, spec.lease_ms);
        let seed = deployment.meet.clone();
        let configs = spec.log_dir.join("zenoh");
        deployment
            .write_all(&credentials, spec.agents, &configs)
            .context("writing the swarm's Zenoh configurations")?;
        Ok(Self {
            launcher: BusConfig::from_file(config_file(&configs, Identity::Role(Role::Launcher))),
            seed,
            configs: Some(configs),
            lease_ms: spec.lease_ms,
        })
    }

    /// The flags that join `role`'s process to the swarm.
    fn child_args(&self, role: Role) -> Vec<String> {
        match &self.configs {
            Some(dir) => vec![
                "--zenoh-config".to_owned(),
                config_file(dir, Identity::Role(role)).display().to_string(),
            ],
            None => vec![
                "--connect".to_owned(),
                self.seed.clone(),
                "--lease-ms".to_owned(),
                self.lease_ms.to_string(),
            ],
        }
    }
}

/// The directory holding this executable's sibling binaries (`sb-world`, `sb-agent`).
pub fn bin_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the swarmbridge executable")?;
    Ok(exe.parent().map(Path::to_path_buf).unwrap_or_default())
}

impl Swarm {
    /// Opens the seed session and spawns the world and the agents.
    pub async fn spawn(spec: &SwarmSpec) -> Result<Self> {
        let run = format!(
            "run{}x{}",
            std::process::id(),
            std::time::UNIX_EPOCH.elapsed()?.as_millis()
        );
        let keys = Keys::new(&run)?;
        std::fs::create_dir_all(&spec.log_dir)
            .with_context(|| format!("creating log directory {}", spec.log_dir.display()))?;
        let links = Links::new(spec)?;
        let bus = Bus::open(&links.launcher)
            .await
            .context("opening the launcher's Zenoh session")?;
        let reports = bus.subscribe::<Report>(&keys.report()).await?;
        let stop = stop_signals()?;

        let bins = &spec.bin_dir;
        let needed: &[&str] = if spec.learner.is_some() {
            &["sb-world", "sb-agent", "sb-learner"]
        } else {
            &["sb-world", "sb-agent"]
        };
        for bin in needed {
            if !bins.join(bin).exists() {
                bail!(
                    "{bin} not found next to swarmbridge in {}: build with `cargo build --workspace`",
                    bins.display()
                );
            }
        }
        let common = |cmd: &mut Command, role: Role| {
            cmd.args(["--run", &run, "--exit-with-stdin"]);
            cmd.args(links.child_args(role));
            if let Some(e) = &spec.experiment {
                cmd.arg("--experiment").arg(e);
            }
        };
        let mut children: Vec<(String, Child)> = Vec::new();
        let mut world = Command::new(bins.join("sb-world"));
        common(&mut world, Role::World);
        world.envs(swarmbridge_bus::swarm_process_env());
        if let Some(n) = spec.episodes {
            world.args(["--episodes", &n.to_string()]);
        }
        world.arg("--json").arg(spec.log_dir.join(WORLD_RESULT));
        world.args(&spec.world_args);
        children.push((WORLD.to_owned(), spawn_logged(world, &spec.log_dir, WORLD)?));
        for i in 0..spec.agents {
            let mut agent = Command::new(bins.join("sb-agent"));
            common(&mut agent, Role::Agent(AgentId::try_from(i)?));
            agent.envs(swarmbridge_bus::swarm_process_env());
            agent.args(["--id", &i.to_string()]);
            agent.args(&spec.agent_args);
            let name = format!("agent {i}");
            children.push((
                name,
                spawn_logged(agent, &spec.log_dir, &format!("agent{i}"))?,
            ));
        }
        if let Some(learner_spec) = &spec.learner {
            let mut learner = Command::new(bins.join("sb-learner"));
            common(&mut learner, Role::Learner);
            learner.arg("--run-dir").arg(&learner_spec.run_dir);
            if learner_spec.resume {
                learner.arg("--resume");
            }
            children.push((
                LEARNER.to_owned(),
                spawn_logged(learner, &spec.log_dir, LEARNER)?,
            ));
        }
        let (tx, exits) = mpsc::unbounded_channel();
        let mut pids = Vec::new();
        let mut lifelines = Vec::new();
        for (name, mut child) in children {
            pids.push((name.clone(), child.id().unwrap_or(0)));
            lifelines.extend(child.stdin.take());
            let tx = tx.clone();
            tokio::spawn(async move {
                let status = child.wait().await;
                let _ = tx.send((name, status));
            });
        }
        Ok(Self {
            keys,
            seed: links.seed,
            bus,
            reports,
            exits,
            children_gone: false,
            pids,
            stop,
            _lifelines: lifelines,
            log_dir: spec.log_dir.clone(),
            done_seen: false,
            pending: None,
        })
    }

    /// The world's result file: its summary of the run, written before it exits cleanly. A
    /// message put just before a process exits can be lost with its links (a QUIC connection
    /// closed with data still unsent), and the world's last report is exactly such a message, so
    /// a run's record is this file, not the bus.
    pub fn world_result(&self) -> PathBuf {
        self.log_dir.join(WORLD_RESULT)
    }

    /// The next event; an error if the launcher was sent SIGINT or SIGTERM (the caller then
    /// shuts the swarm down, as after any error).
    /// Once every child has exited (and each exit was an event), only reports and signals
    /// remain: the world's last reports can arrive after the last exit is seen.
    ///
    /// `Done` comes once: from the bus, or, if the world exited cleanly before its last report
    /// arrived, from [`Swarm::world_result`] just before that exit's event.
    pub async fn next(&mut self) -> Result<SwarmEvent> {
        if let Some(event) = self.pending.take() {
            return Ok(event);
        }
        loop {
            tokio::select! {
                signal = stopped(&mut self.stop) => bail!("{signal}; stopping the swarm"),
                report = self.reports.recv() => match report {
                    Some((_, Report::Episodes(list))) => return Ok(SwarmEvent::Episodes(list)),
                    Some((_, Report::Done { decision_steps_per_s, refused })) => {
                        if !std::mem::replace(&mut self.done_seen, true) {
                            return Ok(SwarmEvent::Done { decision_steps_per_s, refused });
                        }
                    }
                    None => bail!("the launcher's Zenoh session closed"),
                },
                exit = self.exits.recv(), if !self.children_gone => match exit {
                    Some((name, status)) => {
                        let (how, success) = match status {
                            Ok(s) => (describe(s), s.success()),
                            Err(e) => (format!("could not be waited for: {e}"), false),
                        };
                        let exited = SwarmEvent::Exited { name, how, success };
                        if let Some(done) = self.done_from_result(&exited) {
                            self.pending = Some(exited);
                            return Ok(done);
                        }
                        return Ok(exited);
                    }
                    None => self.children_gone = true,
                },
            }
        }
    }

    /// `Done` from the world's result file, if `exited` is the world's clean exit and no `Done`
    /// came over the bus.
    fn done_from_result(&mut self, exited: &SwarmEvent) -> Option<SwarmEvent> {
        let SwarmEvent::Exited {
            name,
            success: true,
            ..
        } = exited
        else {
            return None;
        };
        if name != WORLD || self.done_seen {
            return None;
        }
        match RunSummary::read_json(&self.world_result()) {
            Ok(summary) => {
                self.done_seen = true;
                tracing::debug!("the world's last report was lost; its result file stands in");
                Some(SwarmEvent::Done {
                    decision_steps_per_s: summary.decision_steps_per_s,
                    refused: summary.refused_messages,
                })
            }
            Err(error) => {
                tracing::warn!(%error, "the world exited cleanly without a readable result file");
                None
            }
        }
    }

    /// The process ids, by name (`world`, `agent 0`, …): for fault injection and tools.
    pub fn pids(&self) -> &[(String, u32)] {
        &self.pids
    }

    /// Tells every process to stop and waits for them (killing any still running after `grace`).
    pub async fn shutdown(mut self, grace: Duration) -> Result<()> {
        self.bus
            .put(&self.keys.control(), &Control::Shutdown)
            .await
            .ok();
        let deadline = tokio::time::Instant::now() + grace;
        let mut running = self.pids.len();
        while running > 0 {
            match tokio::time::timeout_at(deadline, self.exits.recv()).await {
                Ok(Some(_)) => running -= 1,
                Ok(None) => break,
                Err(_) => {
                    for (name, pid) in &self.pids {
                        // Best effort: most have exited; kill(2) on a reaped pid just fails.
                        if *pid != 0 {
                            tracing::warn!(%name, pid, "still running after the grace period; killing");
                            let _ = std::process::Command::new("kill")
                                .args(["-KILL", &pid.to_string()])
                                .status();
                        }
                    }
                    break;
                }
            }
        }
        self.bus.close().await.ok();
        Ok(())
    }
}

/// A signal that stops the launcher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopSignal {
    /// SIGINT (Ctrl-C).
    Interrupt,
    /// SIGTERM.
    Terminate,
}

impl std::fmt::Display for StopSignal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Interrupt => "interrupted (SIGINT)",
            Self::Terminate => "terminated (SIGTERM)",
        })
    }
}

/// The first SIGINT or SIGTERM this process received since the first call, latched.
///
/// The first call installs the handlers for good, on a thread of their own, so one command's
/// several swarms (a training and its evaluation, a benchmark's runs) share them: a signal that
/// arrives between two swarms stops the next one at once instead of being lost, which is what
/// per-swarm streams did (tokio delivers a signal only to streams that existed when it came,
/// and its handler, once installed, replaces the default action that would have ended the
/// process). Being on their own thread, they outlive any one runtime.
pub fn stop_signals() -> Result<watch::Receiver<Option<StopSignal>>> {
    static STOP: Mutex<Option<watch::Receiver<Option<StopSignal>>>> = Mutex::new(None);
    let mut stop = STOP
        .lock()
        .map_err(|_| anyhow::anyhow!("the stop-signal registry was poisoned"))?;
    if let Some(rx) = stop.as_ref() {
        return Ok(rx.clone());
    }
    let (tx, rx) = watch::channel(None);
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name("stop-signals".into())
        .spawn(move || {
            let listen = || -> std::io::Result<_> {
                let runtime = tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()?;
                let signals = runtime.block_on(async {
                    Ok::<_, std::io::Error>((
                        signal(SignalKind::interrupt())?,
                        signal(SignalKind::terminate())?,
                    ))
                })?;
                Ok((runtime, signals))
            };
            let (runtime, (mut interrupt, mut terminate)) = match listen() {
                Ok(listening) => {
                    let _ = ready_tx.send(Ok(()));
                    listening
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            runtime.block_on(async move {
                let first = tokio::select! {
                    _ = interrupt.recv() => StopSignal::Interrupt,
                    _ = terminate.recv() => StopSignal::Terminate,
                };
                // Latched: the value stays for every receiver, and tokio's handlers stay
                // installed after the streams drop, so later signals change nothing.
                tx.send_replace(Some(first));
            });
        })
        .context("starting the stop-signal thread")?;
    ready_rx
        .recv()
        .context("the stop-signal thread ended before listening")?
        .context("listening for SIGINT and SIGTERM")?;
    *stop = Some(rx.clone());
    Ok(rx)
}

/// Resolves once a stop signal has been received (at once if it already was).
async fn stopped(stop: &mut watch::Receiver<Option<StopSignal>>) -> StopSignal {
    loop {
        if let Some(signal) = *stop.borrow_and_update() {
            return signal;
        }
        if stop.changed().await.is_err() {
            // The listener ended without a signal (it cannot once listening): none will come.
            return std::future::pending().await;
        }
    }
}

/// Spawns `cmd` with its output in `<dir>/<name>.log`, its stdin a pipe (its lifeline, see
/// `--exit-with-stdin`), killed if dropped.
pub(crate) fn spawn_logged(mut cmd: Command, dir: &Path, name: &str) -> Result<Child> {
    let log = dir.join(format!("{name}.log"));
    let file =
        std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
    cmd.stdin(Stdio::piped())
        .stdout(file.try_clone()?)
        .stderr(file)
        .kill_on_drop(true);
    cmd.spawn()
        .with_context(|| format!("spawning {name} ({:?})", cmd.as_std().get_program()))
}

fn describe(status: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit code {code}"),
        (None, Some(sig)) => format!("killed by signal {sig}"),
        _ => "unknown status".to_owned(),
    }
}
