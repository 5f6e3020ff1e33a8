//! `swarmbridge bench`: the figures of DESIGN §8, measured in one run.
//!
//! - `update_latency_us`: one setpoint update through the neighbour lock with 4 neighbours, from
//!   the safe-tracking step to the commit (the step of a UAV hovering on its setpoint, requests
//!   out, 4 grants back, Algorithm 1 against the granted setpoints, commit; the release that
//!   follows is not counted); each neighbour is a process of its own (`swarmbridge
//!   bench-neighbour`, spawned by the bench) running the real lock state machine, codec and bus;
//!   `first_grant_us` and `grants_latency_us` are the parts of it until the first and the last
//!   grant are in;
//! - `raw_query_rtt_us`: a Zenoh `get` from the requester's session answered by a queryable in
//!   neighbour 1's process, on loopback over plain TCP, timed until the reply is in: the same
//!   processes and the same run as the update it is the reference for;
//! - `raw_fanout_rtt_us`: one `get` that every neighbour's queryable answers, timed until the
//!   fourth reply is in: the exchange an update makes (one request to each neighbour, an answer
//!   from each), without the lock, so that the update's cost over it is the protocol's;
//! - `raw_fanout_by_neighbours_us`: the same `get` answered by the first 1, 2, 3 and 4
//!   neighbours: what each further neighbour process costs the transport on this machine (its
//!   first and last entries are the two figures above). The four are sampled in turn, one query
//!   of each per round, so that the machine's drift within the run falls on all of them alike;
//! - `decision_steps_per_s`: lockstep decision steps per second through the processes (world and
//!   N agents spawned as for `swarmbridge run`), N = 3 and N = 10, random policy, filter on;
//! - `sim_only_steps_per_s`: the same arenas simulated in this process without messaging
//!   (`swarmbridge_sim::reference`), same policy, same seeds.
//!
//! The update and the lockstep are measured as a swarm runs by default, with mutual TLS and
//! access control on every link, and again over plain TCP (`insecure`): the price of the
//! security, in one run.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use nalgebra::Vector2;
use serde::Serialize;
use swarmbridge_bus::{Bus, BusConfig, ProcessArgs, free_loopback_port, free_loopback_udp_port};
use swarmbridge_experiment::Experiment;
use swarmbridge_lock::{LockAgent, LockConfig, Output};
use swarmbridge_protocol::keys::{Keys, Role};
use swarmbridge_protocol::lock::{AgentId, LockMessage};
use swarmbridge_protocol::swarm::{PeerBatch, PeerBody, PeerItem};
use swarmbridge_safety::{Claim, SetGeometry, decide, tracking};
use swarmbridge_sim::ReferenceRunner;
use swarmbridge_task::policy::RandomPolicy;
use swarmbridge_trust::{Credentials, Deployment, Identity, config_file};
use tokio::process::{Child, Command};
use zenoh::query::ConsolidationMode;

use crate::runs::{Echo, run_swarm};
use crate::swarm::{Security, SwarmSpec, spawn_logged};

/// Arguments of `swarmbridge bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Write the figures as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Round trips measured for each latency figure.
    #[arg(long, default_value_t = 2000)]
    samples: usize,
    /// Arenas the world runs in the throughput runs (the agents serve them in batch: a lockstep
    /// round trip costs about the same for 1 arena as for 100, so throughput grows with them).
    #[arg(long, default_value_t = 128)]
    arenas: usize,
    /// Episodes of each throughput run.
    #[arg(long, default_value_t = 128)]
    episodes: usize,
}

/// Percentiles of a latency, µs.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
}

/// A figure for N = 3 and N = 10.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BySize {
    /// N = 3.
    pub n3: f64,
    /// N = 10.
    pub n10: f64,
}

/// One setpoint update through the lock protocol with 4 neighbour processes, and where its
/// time goes.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Update {
    /// From the safe-tracking step to the commit.
    pub update_latency_us: Percentiles,
    /// Until the first of the 4 grants is in: one request out and its answer back.
    pub first_grant_us: Percentiles,
    /// Until the last grant is in; Algorithm 1 and the commit take the rest.
    pub grants_latency_us: Percentiles,
}

/// The figures that depend on how links are secured, over plain TCP.
#[derive(Debug, Serialize)]
pub struct Insecure {
    /// See [`BenchReport::update`].
    #[serde(flatten)]
    pub update: Update,
    /// See [`BenchReport::decision_steps_per_s`].
    pub decision_steps_per_s: BySize,
}

/// Everything `bench` measures.
#[derive(Debug, Serialize)]
pub struct BenchReport {
    /// Raw Zenoh query round trip, plain TCP, between the update's requester and neighbour 1.
    pub raw_query_rtt_us: Percentiles,
    /// One raw Zenoh query fanned out to the 4 neighbours' processes, plain TCP, until every
    /// reply is in: what the transport and the machine charge for the exchange an update makes,
    /// without the lock.
    pub raw_fanout_rtt_us: Percentiles,
    /// One raw Zenoh query answered by the first k neighbours' processes, k = 1..4, plain TCP,
    /// until the k-th reply is in.
    pub raw_fanout_by_neighbours_us: Vec<Percentiles>,
    /// Setpoint update through the lock protocol, 4 neighbours, mutual TLS and access control.
    #[serde(flatten)]
    pub update: Update,
    /// Through the processes, mutual TLS and access control.
    pub decision_steps_per_s: BySize,
    /// The update and the lockstep over plain TCP.
    pub insecure: Insecure,
    /// In one process, without messaging.
    pub sim_only_steps_per_s: BySize,
    /// Arenas and episodes of the throughput runs.
    pub arenas: usize,
    /// See `arenas`.
    pub episodes: usize,
}

fn percentiles(mut samples: Vec<f64>) -> Percentiles {
    samples.sort_by(f64::total_cmp);
    let at = |q: f64| samples[((samples.len() as f64 - 1.0) * q).round() as usize];
    Percentiles {
        p50: at(0.50),
        p99: at(0.99),
    }
}

/// The key of neighbour `id`'s raw round-trip queryable for fan-outs to the first `width`
/// neighbours in the bench run `run` (`id` `*`: every one of them).
fn rtt_key(run: &str, width: u16, id: impl std::fmt::Display) -> String {
    format!("bench/rtt/{run}/{width}/{id}")
}

/// Raw Zenoh: one `get` from `client` on `key`, timed until the `replies`-th answer is in (the
/// queryables of that many neighbour processes match it), or `None` if fewer answered.
async fn raw_query(client: &Bus, key: &str, replies: usize) -> Result<Option<f64>> {
    let t0 = Instant::now();
    let answers = client
        .session()
        .get(key)
        .consolidation(ConsolidationMode::None)
        .timeout(Duration::from_secs(1))
        .await
        .map_err(|e| anyhow::anyhow!("get: {e}"))?;
    let (mut got, mut all_in) = (0, None);
    while let Ok(reply) = answers.recv_async().await {
        if reply.result().is_ok() {
            got += 1;
            if got == replies {
                all_in = Some(t0.elapsed().as_secs_f64() * 1e6);
            }
        }
    }
    Ok(all_in)
}

/// Raw round trips fanned out to the first 1, 2, … of the neighbours of `swarm`, one query of
/// each width per round.
async fn raw_fanouts(swarm: &LockSwarm, samples: usize) -> Result<Vec<Percentiles>> {
    let widths: Vec<u16> = (1..LOCK_AGENTS).collect();
    let mut times = vec![Vec::with_capacity(samples); widths.len()];
    let (mut rounds, mut unanswered) = (0usize, 0usize);
    while times[0].len() < samples {
        rounds += 1;
        for (&width, times) in widths.iter().zip(&mut times) {
            let key = rtt_key(&swarm.run, width, "*");
            match raw_query(&swarm.requester, &key, usize::from(width)).await? {
                // The first queries race the queryables' declarations.
                Some(_) if rounds <= 200 => {}
                Some(us) => times.push(us),
                None => {
                    unanswered += 1;
                    if unanswered > 50 {
                        bail!("not all of {width} neighbours answer the raw round trip on {key}");
                    }
                }
            }
        }
        // A round with an unanswered width is measured again whole, so every width has as many.
        let shortest = times.iter().map(Vec::len).min().unwrap_or(0);
        times.iter_mut().for_each(|t| t.truncate(shortest));
    }
    Ok(times.into_iter().map(percentiles).collect())
}

/// Arguments of `swarmbridge bench-neighbour`, a process the bench spawns for itself.
#[derive(Debug, clap::Args)]
pub struct NeighbourArgs {
    /// This neighbour's agent id, 1..5.
    #[arg(long)]
    id: AgentId,
    #[command(flatten)]
    process: ProcessArgs,
}

/// The lock leases of the bench's requester and neighbours: long enough that no update of the
/// bench times out on a loaded machine.
const BENCH_LOCK: LockConfig = LockConfig {
    grant_validity_us: 200_000,
    freeze_lease_us: 300_000,
};

/// One neighbour of the lock benchmark, a process of its own: the lock state machine answering
/// over its session, and a queryable for the raw round trip, until stdin closes.
pub async fn neighbour(args: &NeighbourArgs) -> Result<()> {
    let id = args.id;
    let run = args.process.run.clone();
    swarmbridge_bus::serve(&args.process, |bus, keys| async move {
        let mut lock = LockAgent::new(id, BENCH_LOCK, [f64::from(id) * 10.0, 0.0])?;
        let mut inbox = bus
            .subscribe::<PeerBatch>(&keys.agent_peer_inbox(id))
            .await?;
        // One queryable for each fan-out this neighbour is part of (the first `width`).
        let mut queryables = Vec::new();
        for width in id..LOCK_AGENTS {
            let own_key = rtt_key(&run, width, id);
            let queryable = bus
                .session()
                .declare_queryable(own_key.clone())
                // Answered from Zenoh's callback thread: no task hop, as a tight server would. On
                // its own key: a query fanned out to several neighbours gets one reply from each.
                .callback(move |query| {
                    let _ = zenoh::Wait::wait(query.reply(&own_key, vec![0u8; 16]));
                })
                .await
                .map_err(|e| anyhow::anyhow!("declaring the queryable: {e}"))?;
            queryables.push(queryable);
        }
        let _token = bus.token(&keys.alive_agent(id)).await?;
        let epoch = Instant::now();
        while let Some((key, batch)) = inbox.recv().await {
            let Some(from) = Keys::trailing_agent(&key) else {
                continue;
            };
            for item in batch.items {
                if let PeerBody::Lock(message) = item.body {
                    let outputs = lock.handle(epoch.elapsed().as_micros() as u64, from, message);
                    send_outputs(&bus, &keys, id, outputs).await?;
                }
            }
        }
        Ok(())
    })
    .await
}

async fn send_outputs(
    bus: &Bus,
    keys: &Keys,
    from: AgentId,
    outputs: Vec<Output>,
) -> Result<Vec<Output>> {
    let mut rest = Vec::new();
    for output in outputs {
        match output {
            Output::Send { to, message } => {
                let batch = PeerBatch {
                    from,
                    items: vec![PeerItem {
                        arena: 0,
                        episode: 0,
                        body: PeerBody::Lock(message),
                    }],
                };
                bus.put(&keys.agent_from_peer(to, from), &batch).await?;
            }
            other => rest.push(other),
        }
    }
    Ok(rest)
}

/// Agents of the lock benchmark: the requester and its 4 neighbours.
const LOCK_AGENTS: u16 = 5;

/// The processes of the lock benchmark: the requester (agent 0, the seed) is this process's
/// session, its 4 neighbours processes of their own, joined over plain TCP or as a swarm is
/// (credentials of its own in `dir`, mutual TLS, access control).
struct LockSwarm {
    run: String,
    keys: Keys,
    requester: Bus,
    /// Held for their stdin: a neighbour leaves when its pipe closes.
    _neighbours: Vec<Child>,
}

impl LockSwarm {
    async fn spawn(security: &Security, dir: &Path) -> Result<Self> {
        let run = format!("bench{}x{}", std::process::id(), link_slug(security));
        let keys = Keys::new(&run)?;
        let (requester, joins): (BusConfig, Vec<Vec<String>>) = if *security == Security::Insecure {
            let port = free_loopback_port()?;
            let seed = format!("tcp/127.0.0.1:{port}");
            let join = vec!["--connect".to_owned(), seed.clone()];
            (
                BusConfig {
                    listen: Some(vec![seed]),
                    ..BusConfig::default()
                },
                (1..LOCK_AGENTS).map(|_| join.clone()).collect(),
            )
        } else {
            let agents = usize::from(LOCK_AGENTS);
            let dir = dir.join("lock-credentials");
            let credentials = Credentials::generate(&dir, &Identity::all(agents), &[])?;
            let deployment = Deployment::loopback(
                Identity::Role(Role::Agent(0)),
                free_loopback_udp_port()?,
                1000,
            );
            let configs = dir.join("zenoh");
            deployment.write_all(&credentials, agents, &configs)?;
            let file = |i| config_file(&configs, Identity::Role(Role::Agent(i)));
            (
                BusConfig::from_file(file(0)),
                (1..LOCK_AGENTS)
                    .map(|i| vec!["--zenoh-config".to_owned(), file(i).display().to_string()])
                    .collect(),
            )
        };
        let requester = Bus::open(&requester)
            .await
            .context("opening the requester's Zenoh session")?;
        let mut alive = requester.watch(&keys.alive_agents()).await?;
        let exe = std::env::current_exe().context("locating the swarmbridge executable")?;
        let mut neighbours = Vec::new();
        for (id, join) in (1..LOCK_AGENTS).zip(joins) {
            let mut cmd = Command::new(&exe);
            cmd.args(["bench-neighbour", "--id", &id.to_string(), "--run", &run])
                .arg("--exit-with-stdin")
                .args(join)
                .envs(swarmbridge_bus::swarm_process_env());
            let name = format!("neighbour{id}-{}", link_slug(security));
            neighbours.push(spawn_logged(cmd, dir, &name)?);
        }
        let mut ready = std::collections::BTreeSet::new();
        let deadline = tokio::time::Instant::now() + NEIGHBOURS_READY;
        while ready.len() < neighbours.len() {
            match tokio::time::timeout_at(deadline, alive.recv()).await {
                Ok(Some((key, true))) => {
                    ready.extend(Keys::trailing_agent(&key));
                }
                Ok(Some(_)) => {}
                Ok(None) | Err(_) => bail!(
                    "{} of the bench's {} neighbours came up within {NEIGHBOURS_READY:?} (logs in {})",
                    ready.len(),
                    neighbours.len(),
                    dir.display()
                ),
            }
        }
        Ok(Self {
            run,
            keys,
            requester,
            _neighbours: neighbours,
        })
    }

    async fn close(self) {
        self.requester.close().await.ok();
    }
}

/// How long the bench waits for its neighbour processes to join.
const NEIGHBOURS_READY: Duration = Duration::from_secs(30);

/// Setpoint updates of agent 0 through the lock with its 4 neighbours.
async fn update_latency(samples: usize, swarm: &LockSwarm) -> Result<Update> {
    let (keys, requester_bus) = (&swarm.keys, &swarm.requester);
    let mut inbox = requester_bus
        .subscribe::<PeerBatch>(&keys.agent_peer_inbox(0))
        .await?;
    let mut lock = LockAgent::new(0, BENCH_LOCK, [0.0, 0.0])?;
    let task = Experiment::default().task;
    let design = Experiment::default().design()?;
    let sets = SetGeometry::new(&design, task.filter.pair_test, task.setpoint_z());
    let mut setpoint = Vector2::zeros();
    let epoch = Instant::now();
    let now = || epoch.elapsed().as_micros() as u64;
    let mut times = Vec::with_capacity(samples);
    let mut first_grants = Vec::with_capacity(samples);
    let mut grants_times = Vec::with_capacity(samples);
    let mut attempts = 0usize;
    while times.len() < samples {
        attempts += 1;
        if attempts > 20 * samples + 1000 {
            bail!(
                "the lock benchmark made no progress ({} of {samples} updates)",
                times.len()
            );
        }
        // To and fro along x, 0.2 m each way.
        let target = Vector2::new(((attempts % 2) as f64) * 0.2, 0.0);
        let t0 = Instant::now();
        let hovering = sets.setpoint_state(setpoint);
        let Some(proposed) = tracking::propose(&sets, &hovering, setpoint, target) else {
            continue;
        };
        let (mut elapsed, mut first, mut granted) = (None, None, None);
        let outputs = lock
            .begin(now(), [proposed.x, proposed.y], 1..LOCK_AGENTS)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut pending = send_outputs(requester_bus, keys, 0, outputs).await?;
        let committed = loop {
            if let Some(output) = pending.pop() {
                match output {
                    // The neighbours sit 10 m apart: Algorithm 1 commits.
                    Output::Check { grants, .. } => {
                        granted = Some(t0.elapsed());
                        let claims: Vec<(AgentId, Claim)> = grants
                            .iter()
                            .map(|&(id, sp)| (id, Claim::settled(Vector2::new(sp[0], sp[1]))))
                            .collect();
                        let commit = decide(&sets, proposed, claims.iter().map(|(id, c)| (*id, c)))
                            .is_commit();
                        let outputs = lock.resolve(now(), commit);
                        // The update is committed when resolve says so; the outcomes that follow
                        // are the release, sent after the clock stops.
                        if outputs
                            .iter()
                            .any(|o| matches!(o, Output::Committed { .. }))
                        {
                            elapsed = Some(t0.elapsed());
                        }
                        pending.extend(send_outputs(requester_bus, keys, 0, outputs).await?);
                    }
                    Output::Committed { .. } => {
                        setpoint = proposed;
                        break true;
                    }
                    Output::Aborted { .. } => break false,
                    Output::Send { .. } => {}
                }
                continue;
            }
            let deadline = Duration::from_millis(500);
            let Ok(Some((key, batch))) = tokio::time::timeout(deadline, inbox.recv()).await else {
                let outputs = lock.tick(now() + 1_000_000);
                pending.extend(send_outputs(requester_bus, keys, 0, outputs).await?);
                if pending.is_empty() {
                    break false;
                }
                continue;
            };
            let Some(from) = Keys::trailing_agent(&key) else {
                continue;
            };
            for item in batch.items {
                if let PeerBody::Lock(message) = item.body {
                    if matches!(message, LockMessage::Grant { .. }) {
                        first.get_or_insert_with(|| t0.elapsed());
                    }
                    let outputs = lock.handle(now(), from, message);
                    pending.extend(send_outputs(requester_bus, keys, 0, outputs).await?);
                }
            }
        };
        // The first updates race the subscriptions' declarations.
        if let (true, Some(elapsed), Some(first), Some(granted)) =
            (committed, elapsed, first, granted)
            && attempts > 200
        {
            times.push(elapsed.as_secs_f64() * 1e6);
            first_grants.push(first.as_secs_f64() * 1e6);
            grants_times.push(granted.as_secs_f64() * 1e6);
        }
    }
    Ok(Update {
        update_latency_us: percentiles(times),
        first_grant_us: percentiles(first_grants),
        grants_latency_us: percentiles(grants_times),
    })
}

fn experiment(agents: usize, arenas: usize, episodes: usize) -> Experiment {
    let mut e = Experiment {
        name: format!("bench-n{agents}"),
        ..Experiment::default()
    };
    e.task.agents = agents;
    e.run.arenas = arenas;
    e.run.episodes = episodes;
    e
}

/// The same arenas and episodes as the process run, in this process.
fn sim_only(experiment: &Experiment) -> Result<f64> {
    let design = experiment.design()?;
    let mut runner = ReferenceRunner::new(experiment.task.clone(), design)?;
    let t0 = Instant::now();
    let mut steps = 0usize;
    for arena in 0..experiment.run.arenas {
        for episode in 0..experiment.episodes_of_arena(arena) {
            let seed = experiment.episode_seed(arena, episode);
            let mut policies = RandomPolicy::team(seed, experiment.task.agents);
            steps += runner.run_episode(seed, &mut policies).decision_steps;
        }
    }
    Ok(steps as f64 / t0.elapsed().as_secs_f64())
}

async fn through_processes(
    experiment: &Experiment,
    dir: &Path,
    security: &Security,
) -> Result<f64> {
    let file = dir.join(format!("{}.toml", experiment.name));
    std::fs::write(&file, toml::to_string(experiment)?)
        .with_context(|| format!("writing {}", file.display()))?;
    let mut spec = SwarmSpec::new(
        Some(file),
        experiment.task.agents,
        dir.join(format!("{}-{security:?}", experiment.name)),
    )?;
    spec.security = security.clone();
    let summary = run_swarm(&spec, experiment.run.episodes, Echo::Nothing).await?;
    if summary.safety_violations != 0 {
        bail!(
            "{} safety violations in the benchmark run",
            summary.safety_violations
        );
    }
    Ok(summary.decision_steps_per_s)
}

/// A short name of the links, for run names and log files.
fn link_slug(security: &Security) -> &'static str {
    match security {
        Security::Insecure => "tcp",
        Security::Fresh | Security::Credentials(_) => "mtls",
    }
}

fn link_name(security: &Security) -> &'static str {
    match security {
        Security::Insecure => "plain TCP",
        Security::Fresh | Security::Credentials(_) => "mutual TLS (QUIC) and access control",
    }
}

/// Runs the command.
pub async fn run(args: &Args) -> Result<()> {
    if cfg!(debug_assertions) {
        eprintln!("warning: a debug build; benchmark a release build (cargo build --release)");
    }
    let dir = std::env::temp_dir().join(format!("swarmbridge-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    // Secured (as a swarm runs by default) first, then plain TCP.
    let securities = [Security::Fresh, Security::Insecure];
    let mut update = Vec::new();
    let mut fanouts = Vec::new();
    for security in &securities {
        let swarm = LockSwarm::spawn(security, &dir).await?;
        if *security == Security::Insecure {
            eprintln!(
                "raw Zenoh query round trip to the first 1, 2, 3 and 4 neighbours, plain TCP ({} \
                 samples each)…",
                args.samples
            );
            fanouts = raw_fanouts(&swarm, args.samples).await?;
        }
        eprintln!(
            "setpoint update through the lock, 4 neighbour processes, {} ({} samples)…",
            link_name(security),
            args.samples
        );
        update.push(update_latency(args.samples, &swarm).await?);
        swarm.close().await;
    }
    let (Some(&raw_query_rtt_us), Some(&raw_fanout_rtt_us)) = (fanouts.first(), fanouts.last())
    else {
        bail!("no plain-TCP pass measured the raw round trips");
    };
    let mut through = [[0.0; 2]; 2];
    let mut local = [0.0; 2];
    for (k, n) in [3usize, 10].into_iter().enumerate() {
        let e = experiment(n, args.arenas, args.episodes);
        for (s, security) in securities.iter().enumerate() {
            eprintln!(
                "N = {n}: {} episodes over {} arenas through the processes, {}…",
                args.episodes,
                args.arenas,
                link_name(security)
            );
            through[s][k] = through_processes(&e, &dir, security).await?;
        }
        eprintln!("N = {n}: the same in one process…");
        local[k] = sim_only(&e)?;
    }
    let by_size = |t: [f64; 2]| BySize {
        n3: t[0],
        n10: t[1],
    };
    let report = BenchReport {
        raw_query_rtt_us,
        raw_fanout_rtt_us,
        raw_fanout_by_neighbours_us: fanouts,
        update: update[0],
        decision_steps_per_s: by_size(through[0]),
        insecure: Insecure {
            update: update[1],
            decision_steps_per_s: by_size(through[1]),
        },
        sim_only_steps_per_s: BySize {
            n3: local[0],
            n10: local[1],
        },
        arenas: args.arenas,
        episodes: args.episodes,
    };
    let (raw, fan) = (report.raw_query_rtt_us, report.raw_fanout_rtt_us);
    let widths: Vec<String> = report
        .raw_fanout_by_neighbours_us
        .iter()
        .map(|w| format!("{:.1}", w.p50))
        .collect();
    println!(
        "raw query RTT (TCP) p50 {:.1} µs p99 {:.1} µs; fanned out to 4 neighbours p50 {:.1} µs \
         p99 {:.1} µs (update over TCP {:.2}× the fan-out); p50 to the first 1, 2, 3, 4 \
         neighbours: {} µs",
        raw.p50,
        raw.p99,
        fan.p50,
        fan.p99,
        report.insecure.update.update_latency_us.p50 / fan.p50,
        widths.join(", ")
    );
    for (name, update, through) in [
        ("mTLS", report.update, report.decision_steps_per_s),
        (
            "TCP",
            report.insecure.update,
            report.insecure.decision_steps_per_s,
        ),
    ] {
        let u = update.update_latency_us;
        println!(
            "{name:>4}: update p50 {:.1} µs ({:.2}× raw) p99 {:.1} µs; first grant in at p50 \
             {:.1} µs, the last at {:.1} µs | decision steps/s through processes N=3 {:.0}, N=10 {:.0}",
            u.p50,
            u.p50 / raw.p50,
            u.p99,
            update.first_grant_us.p50,
            update.grants_latency_us.p50,
            through.n3,
            through.n10
        );
    }
    println!(
        "decision steps/s in one process: N=3 {:.0}, N=10 {:.0}",
        report.sim_only_steps_per_s.n3, report.sim_only_steps_per_s.n10
    );
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    std::fs::remove_dir_all(&dir).ok();
    Ok(())
}
