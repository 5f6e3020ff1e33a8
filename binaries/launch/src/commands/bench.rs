//! `swarmbridge bench`: the figures of DESIGN §8, measured in one run.
//!
//! - `raw_query_rtt_us`: a Zenoh `get` answered by a queryable in another session, on loopback;
//! - `update_latency_us`: one setpoint update through the neighbour lock with 4 neighbours, from
//!   the safe-tracking step to the commit (the step of a UAV hovering on its setpoint, requests
//!   out, 4 grants back, Algorithm 1 against the granted setpoints, commit; the release that
//!   follows is not counted), each neighbour in its own Zenoh session (tasks of this process, not
//!   processes of their own) running the real lock state machine, codec and bus;
//! - `decision_steps_per_s`: lockstep decision steps per second through the processes (world and
//!   N agents spawned as for `swarmbridge run`), N = 3 and N = 10, random policy, filter on;
//! - `sim_only_steps_per_s`: the same arenas simulated in this process without messaging
//!   (`swarmbridge_sim::reference`), same policy, same seeds.
//!
//! The update and the lockstep are measured as a swarm runs by default, with mutual TLS and
//! access control on every link, and again over plain TCP (`insecure`): the price of the
//! security, in one run.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use nalgebra::Vector2;
use serde::Serialize;
use swarmbridge_bus::{Bus, BusConfig, free_loopback_port, free_loopback_udp_port};
use swarmbridge_experiment::Experiment;
use swarmbridge_lock::{LockAgent, LockConfig, Output};
use swarmbridge_protocol::keys::Role;
use swarmbridge_protocol::lock::AgentId;
use swarmbridge_protocol::swarm::{PeerBatch, PeerBody, PeerItem};
use swarmbridge_safety::{Claim, SetGeometry, decide, tracking};
use swarmbridge_sim::ReferenceRunner;
use swarmbridge_task::policy::RandomPolicy;
use swarmbridge_trust::{Credentials, Deployment, Identity, config_file};
use zenoh::query::ConsolidationMode;

use crate::runs::run_swarm;
use crate::swarm::{Security, SwarmSpec};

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

/// The figures that depend on how links are secured, over plain TCP.
#[derive(Debug, Serialize)]
pub struct Insecure {
    /// See [`BenchReport::update_latency_us`].
    pub update_latency_us: Percentiles,
    /// See [`BenchReport::decision_steps_per_s`].
    pub decision_steps_per_s: BySize,
}

/// Everything `bench` measures.
#[derive(Debug, Serialize)]
pub struct BenchReport {
    /// Raw Zenoh query round trip, plain TCP.
    pub raw_query_rtt_us: Percentiles,
    /// Setpoint update through the lock protocol, 4 neighbours, mutual TLS and access control.
    pub update_latency_us: Percentiles,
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

async fn session_pair_config() -> Result<(BusConfig, BusConfig)> {
    let port = free_loopback_port()?;
    let seed = BusConfig {
        listen: Some(vec![format!("tcp/127.0.0.1:{port}")]),
        ..BusConfig::default()
    };
    let join = BusConfig {
        connect: Some(vec![format!("tcp/127.0.0.1:{port}")]),
        ..BusConfig::default()
    };
    Ok((seed, join))
}

/// Raw Zenoh: `get` on one session, a queryable replying on another.
async fn raw_query_rtt(samples: usize) -> Result<Percentiles> {
    let (seed, join) = session_pair_config().await?;
    let server = Bus::open(&seed).await?;
    let client = Bus::open(&join).await?;
    let _queryable = server
        .session()
        .declare_queryable("bench/rtt")
        .callback(|query| {
            let key = query.key_expr().clone();
            // Answer from the callback thread: no task hop, as a tight server would.
            let _ = zenoh::Wait::wait(query.reply(key, vec![0u8; 16]));
        })
        .await
        .map_err(|e| anyhow::anyhow!("declaring the queryable: {e}"))?;
    let mut times = Vec::with_capacity(samples);
    let mut warm = 0;
    while times.len() < samples {
        let t0 = Instant::now();
        let replies = client
            .session()
            .get("bench/rtt")
            .consolidation(ConsolidationMode::None)
            .await
            .map_err(|e| anyhow::anyhow!("get: {e}"))?;
        let mut got = false;
        while let Ok(reply) = replies.recv_async().await {
            got |= reply.result().is_ok();
        }
        // The first queries race the queryable's declaration; only answered ones count.
        if got {
            if warm < 200 {
                warm += 1;
            } else {
                times.push(t0.elapsed().as_secs_f64() * 1e6);
            }
        }
    }
    client.close().await.ok();
    server.close().await.ok();
    Ok(percentiles(times))
}

/// One neighbour: a lock state machine answering over its own session.
async fn neighbour(
    bus: Bus,
    keys: swarmbridge_protocol::keys::Keys,
    id: AgentId,
    config: LockConfig,
) -> Result<()> {
    let mut lock = LockAgent::new(id, config, [f64::from(id) * 10.0, 0.0])?;
    let mut inbox = bus
        .subscribe::<PeerBatch>(&keys.agent_peer_inbox(id))
        .await?;
    let epoch = Instant::now();
    while let Some((key, batch)) = inbox.recv().await {
        let Some(from) = swarmbridge_protocol::keys::Keys::trailing_agent(&key) else {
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
}

async fn send_outputs(
    bus: &Bus,
    keys: &swarmbridge_protocol::keys::Keys,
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

/// The sessions of the lock benchmark, the requester's (agent 0, the seed) first: plain TCP, or
/// as a swarm has them (credentials of its own in `dir`, mutual TLS, access control).
async fn lock_sessions(security: &Security, dir: &std::path::Path) -> Result<Vec<BusConfig>> {
    if *security == Security::Insecure {
        let (seed, join) = session_pair_config().await?;
        let mut configs = vec![seed];
        configs.extend((1..LOCK_AGENTS).map(|_| join.clone()));
        return Ok(configs);
    }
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
    Ok((0..LOCK_AGENTS)
        .map(|i| BusConfig::from_file(config_file(&configs, Identity::Role(Role::Agent(i)))))
        .collect())
}

/// Setpoint updates through the lock with 4 neighbours, over `sessions` ([`lock_sessions`]).
async fn update_latency(samples: usize, sessions: &[BusConfig]) -> Result<Percentiles> {
    let keys = swarmbridge_protocol::keys::Keys::new(&format!("bench{}", std::process::id()))?;
    let config = LockConfig {
        grant_validity_us: 200_000,
        freeze_lease_us: 300_000,
    }
    .validate()?;
    let requester_bus = Bus::open(&sessions[0]).await?;
    let mut tasks = Vec::new();
    for (id, session) in (1..LOCK_AGENTS).zip(&sessions[1..]) {
        let bus = Bus::open(session).await?;
        tasks.push(tokio::spawn(neighbour(bus, keys.clone(), id, config)));
    }
    let mut inbox = requester_bus
        .subscribe::<PeerBatch>(&keys.agent_peer_inbox(0))
        .await?;
    let mut lock = LockAgent::new(0, config, [0.0, 0.0])?;
    let task = Experiment::default().task;
    let design = Experiment::default().design()?;
    let sets = SetGeometry::new(&design, task.filter.pair_test, task.setpoint_z());
    let mut setpoint = Vector2::zeros();
    let epoch = Instant::now();
    let now = || epoch.elapsed().as_micros() as u64;
    let mut times = Vec::with_capacity(samples);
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
        let mut elapsed = None;
        let outputs = lock
            .begin(now(), [proposed.x, proposed.y], 1..LOCK_AGENTS)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut pending = send_outputs(&requester_bus, &keys, 0, outputs).await?;
        let committed = loop {
            if let Some(output) = pending.pop() {
                match output {
                    // The neighbours sit 10 m apart: Algorithm 1 commits.
                    Output::Check { grants, .. } => {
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
                        pending.extend(send_outputs(&requester_bus, &keys, 0, outputs).await?);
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
                pending.extend(send_outputs(&requester_bus, &keys, 0, outputs).await?);
                if pending.is_empty() {
                    break false;
                }
                continue;
            };
            let Some(from) = swarmbridge_protocol::keys::Keys::trailing_agent(&key) else {
                continue;
            };
            for item in batch.items {
                if let PeerBody::Lock(message) = item.body {
                    let outputs = lock.handle(now(), from, message);
                    pending.extend(send_outputs(&requester_bus, &keys, 0, outputs).await?);
                }
            }
        };
        // The first updates race the subscriptions' declarations.
        if let (true, Some(elapsed)) = (committed, elapsed)
            && attempts > 200
        {
            times.push(elapsed.as_secs_f64() * 1e6);
        }
    }
    for t in tasks {
        t.abort();
    }
    requester_bus.close().await.ok();
    Ok(percentiles(times))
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
    dir: &std::path::Path,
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
    let summary = run_swarm(&spec, experiment.run.episodes, true).await?;
    if summary.safety_violations != 0 {
        bail!(
            "{} safety violations in the benchmark run",
            summary.safety_violations
        );
    }
    Ok(summary.decision_steps_per_s)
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
    eprintln!("raw Zenoh query round trip ({} samples)…", args.samples);
    let raw_query_rtt_us = raw_query_rtt(args.samples).await?;
    // Secured (as a swarm runs by default) first, then plain TCP.
    let securities = [Security::Fresh, Security::Insecure];
    let mut update = Vec::new();
    for security in &securities {
        eprintln!(
            "setpoint update through the lock, 4 neighbours, {} ({} samples)…",
            link_name(security),
            args.samples
        );
        let sessions = lock_sessions(security, &dir).await?;
        update.push(update_latency(args.samples, &sessions).await?);
    }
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
        update_latency_us: update[0],
        decision_steps_per_s: by_size(through[0]),
        insecure: Insecure {
            update_latency_us: update[1],
            decision_steps_per_s: by_size(through[1]),
        },
        sim_only_steps_per_s: BySize {
            n3: local[0],
            n10: local[1],
        },
        arenas: args.arenas,
        episodes: args.episodes,
    };
    let raw = report.raw_query_rtt_us;
    println!(
        "raw query RTT (TCP) p50 {:.1} µs p99 {:.1} µs",
        raw.p50, raw.p99
    );
    for (name, update, through) in [
        (
            "mTLS",
            report.update_latency_us,
            report.decision_steps_per_s,
        ),
        (
            "TCP",
            report.insecure.update_latency_us,
            report.insecure.decision_steps_per_s,
        ),
    ] {
        println!(
            "{name:>4}: update p50 {:.1} µs ({:.2}× raw) p99 {:.1} µs | decision steps/s through \
             processes N=3 {:.0}, N=10 {:.0}",
            update.p50,
            update.p50 / raw.p50,
            update.p99,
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
