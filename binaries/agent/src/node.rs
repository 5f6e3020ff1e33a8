//! The agent process's I/O shell: Zenoh in, one [`ArenaAgent`] per arena, Zenoh out.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use swarmbridge_bus::Bus;
use swarmbridge_experiment::{Experiment, PolicyKind};
use swarmbridge_lock::LockConfig;
use swarmbridge_protocol::keys::Keys;
use swarmbridge_protocol::learning::{TransitionBatch, Weights};
use swarmbridge_protocol::lock::AgentId;
use swarmbridge_protocol::swarm::{AgentToWorld, Control, PeerBatch, Report, WorldToAgent};
use swarmbridge_safety::SetGeometry;
use swarmbridge_task::observation::ObservationLayout;
use swarmbridge_task::policy::RandomPolicy;

use crate::core::{ArenaAgent, Outbox, Shared};
use crate::policy::{AgentPolicy, LearnedPolicy, Ready};

/// How long an agent waits for a world that liveliness says is gone to come back (a partition
/// heals; a crash does not) before it leaves.
const WORLD_GRACE: Duration = Duration::from_secs(20);

/// Runs agent `id` of an experiment until the world has run every episode (or is gone for good)
/// or the launcher says stop. A learned
/// policy acts with the weights of `checkpoint` (evaluation) or, without one, with the learner's
/// pushes, sending it every transition (training).
pub async fn run(
    bus: &Bus,
    keys: &Keys,
    experiment: &Experiment,
    id: AgentId,
    checkpoint: Option<&Path>,
) -> Result<()> {
    let design = experiment.design()?;
    let task = experiment.task.clone();
    if usize::from(id) >= task.agents {
        bail!("agent id {id} is not in 0..{}", task.agents);
    }
    let lock = LockConfig {
        grant_validity_us: experiment.lock.grant_validity_ms * 1000,
        freeze_lease_us: experiment.lock.freeze_lease_ms * 1000,
    }
    .validate()
    .context("lock leases")?;
    let training = experiment.policy == PolicyKind::Learned && checkpoint.is_none();
    let shared = Shared {
        id,
        sets: SetGeometry::new(&design, task.filter.pair_test, task.setpoint_z()),
        layout: ObservationLayout::new(&task),
        lock,
        status_wait_us: experiment.lock.grant_validity_ms * 1000,
        record_transitions: training,
        task,
    };
    let arena_count = experiment.run.arenas;
    let mut policy = match experiment.policy {
        PolicyKind::Random => AgentPolicy::Random(
            (0..arena_count)
                .map(|a| {
                    RandomPolicy::new(experiment.run.seed ^ ((a as u64) << 40), usize::from(id))
                })
                .collect(),
        ),
        PolicyKind::Slot => AgentPolicy::Slot,
        PolicyKind::Learned => {
            // One core per process: the swarm's processes share the machine's cores.
            tch::set_num_threads(1);
            let seed = experiment.learning.seed ^ experiment.run.seed;
            AgentPolicy::Learned(Box::new(match checkpoint {
                Some(dir) => LearnedPolicy::from_checkpoint(
                    &shared.layout,
                    arena_count,
                    seed,
                    usize::from(id),
                    dir,
                    experiment.learning.eval_epsilon,
                )
                .with_context(|| format!("loading the checkpoint {}", dir.display()))?,
                None => {
                    LearnedPolicy::for_training(&shared.layout, arena_count, seed, usize::from(id))
                        .exploring_with_slot(experiment.learning.explore_slot_fraction)
                        .demonstrating(experiment.demonstrations())
                }
            }))
        }
    };
    let mut arenas: Vec<ArenaAgent> = (0..arena_count)
        .map(|a| ArenaAgent::new(&shared, a as u16))
        .collect();

    let mut from_world = bus
        .subscribe::<WorldToAgent>(&keys.agent_from_world(id))
        .await?;
    let mut from_peers = bus
        .subscribe::<PeerBatch>(&keys.agent_peer_inbox(id))
        .await?;
    let mut control = bus.subscribe::<Control>(&keys.control()).await?;
    let mut weights = if training {
        Some(bus.subscribe::<Weights>(&keys.weights()).await?)
    } else {
        None
    };
    let mut peers_alive = bus.watch(&keys.alive_agents()).await?;
    let mut world_alive = bus.watch(&keys.alive_world()).await?;
    let mut world_reports = bus.subscribe::<Report>(&keys.report()).await?;
    if training {
        // The world starts once every agent is present; a training agent is present only once
        // the learner is, so no episode starts before its transitions have somewhere to go.
        let mut learner = bus.watch(&keys.alive_learner()).await?;
        tracing::info!(agent = id, "waiting for the learner");
        while !matches!(learner.recv().await, Some((_, true)) | None) {}
    }
    // Declared last: the world starts sending once it sees this, so every subscription is ready.
    let _token = bus.token(&keys.alive_agent(id)).await?;
    tracing::info!(agent = id, arenas = arenas.len(), "agent ready");

    let epoch = Instant::now();
    let now_us = || epoch.elapsed().as_micros() as u64;
    let mut out = Outbox::default();
    let mut world_seen = false;
    // Since when liveliness has said the world is gone, while it has not said it is back.
    let mut world_lost_at: Option<Instant> = None;
    let mut sent_total = 0u64;
    loop {
        let deadline = arenas.iter().filter_map(ArenaAgent::next_deadline).min();
        tokio::select! {
            message = from_world.recv() => {
                let Some((_, batch)) = message else { break };
                on_world(&mut arenas, &shared, now_us(), &batch, &mut out);
                while let Some((_, batch)) = from_world.try_recv() {
                    on_world(&mut arenas, &shared, now_us(), &batch, &mut out);
                }
            }
            message = from_peers.recv() => {
                let Some((key, batch)) = message else { break };
                on_peers(bus, keys, &mut arenas, &shared, now_us(), &key, &batch, &mut out);
                while let Some((key, batch)) = from_peers.try_recv() {
                    on_peers(bus, keys, &mut arenas, &shared, now_us(), &key, &batch, &mut out);
                }
            }
            change = peers_alive.recv() => {
                if let Some((key, alive)) = change
                    && let Some(peer) = Keys::trailing_agent(&key)
                        .filter(|&p| p != id && usize::from(p) < shared.task.agents)
                {
                    let now = now_us();
                    if !alive {
                        tracing::warn!(agent = id, peer, "neighbour lost (liveliness)");
                    }
                    for a in &mut arenas {
                        if alive {
                            a.neighbour_present(peer);
                        } else {
                            a.neighbour_lost(&shared, now, peer, &mut out);
                        }
                    }
                }
            }
            change = world_alive.recv() => {
                match change {
                    Some((_, true)) => {
                        if world_lost_at.take().is_some() {
                            tracing::info!(agent = id, "the world is back");
                        }
                        world_seen = true;
                    }
                    Some((_, false)) if world_seen => {
                        // Cut off, or gone for good: wait a while before deciding which.
                        tracing::warn!(agent = id, grace = ?WORLD_GRACE, "the world is out of reach");
                        world_lost_at = Some(Instant::now());
                    }
                    Some(_) => {}
                    None => break,
                }
            }
            report = world_reports.recv() => {
                if matches!(report, Some((_, Report::Done { .. })) | None) {
                    tracing::info!(agent = id, "the world has run every episode; exiting");
                    break;
                }
            }
            () = sleep_until_instant(world_lost_at.map(|at| at + WORLD_GRACE)) => {
                tracing::info!(agent = id, "the world did not come back; exiting");
                break;
            }
            command = control.recv() => {
                if matches!(command, Some((_, Control::Shutdown)) | None) {
                    break;
                }
            }
            push = recv_weights(&mut weights) => {
                // Between decisions: every decision so far used one version, the next ones the new.
                if let (Some((_, w)), AgentPolicy::Learned(p)) = (push, &mut policy) {
                    match p.update(&w) {
                        Ok(true) => tracing::debug!(agent = id, version = w.version, "new weights"),
                        Ok(false) => {}
                        Err(error) => tracing::warn!(agent = id, %error, "weights refused; keeping the old"),
                    }
                }
            }
            () = sleep_until_us(epoch, deadline) => {
                let now = now_us();
                for a in &mut arenas {
                    a.tick(&shared, now, &mut out);
                }
            }
        }
        decide_ready(&mut arenas, &mut policy, &shared, &mut out);
        if !out.transitions.is_empty() {
            let items = std::mem::take(&mut out.transitions);
            sent_total += items.len() as u64;
            bus.put(
                &keys.learner_from_agent(id),
                &TransitionBatch {
                    agent: id,
                    sent_total,
                    items,
                },
            )
            .await?;
        }
        flush(bus, keys, id, &mut out).await?;
    }
    // With the world's own counts, how many messages between neighbours an agent's decision
    // step took.
    let counts = bus.counters().snapshot();
    tracing::info!(
        agent = id,
        sent = counts.sent,
        received = counts.received,
        refused = counts.refused,
        "leaving"
    );
    Ok(())
}

/// The next weights push, or never when not training.
async fn recv_weights(
    inbox: &mut Option<swarmbridge_bus::Inbox<Weights>>,
) -> Option<(String, Weights)> {
    match inbox {
        Some(inbox) => inbox.recv().await,
        None => std::future::pending().await,
    }
}

/// Chooses the actions of every arena whose decision is ready, in one call of the policy.
fn decide_ready(
    arenas: &mut [ArenaAgent],
    policy: &mut AgentPolicy,
    shared: &Shared,
    out: &mut Outbox,
) {
    let ready: Vec<Ready<'_>> = arenas
        .iter()
        .filter_map(|a| {
            a.decision(shared).map(|input| Ready {
                arena: usize::from(a.arena()),
                episode: a.episode(),
                decision_step: a.decision_step(),
                input,
            })
        })
        .collect();
    if ready.is_empty() {
        return;
    }
    let actions = policy.act(&ready);
    let chosen: Vec<(usize, bool)> = ready
        .iter()
        .map(|r| (r.arena, policy.demonstrates(r)))
        .collect();
    drop(ready);
    let version = policy.weights_version();
    for ((arena, demonstrated), action) in chosen.into_iter().zip(actions) {
        if let Some(a) = arenas.get_mut(arena) {
            a.act(shared, action, version, demonstrated, out);
        }
    }
}

async fn sleep_until_instant(at: Option<Instant>) {
    match at {
        Some(at) => tokio::time::sleep_until(at.into()).await,
        None => std::future::pending().await,
    }
}

async fn sleep_until_us(epoch: Instant, deadline_us: Option<u64>) {
    match deadline_us {
        Some(us) => tokio::time::sleep_until((epoch + Duration::from_micros(us)).into()).await,
        None => std::future::pending().await,
    }
}

fn on_world(
    arenas: &mut [ArenaAgent],
    shared: &Shared,
    now_us: u64,
    batch: &WorldToAgent,
    out: &mut Outbox,
) {
    for event in &batch.events {
        match arenas.get_mut(usize::from(event.arena)) {
            Some(a) => a.on_event(shared, now_us, event, out),
            None => tracing::warn!(arena = event.arena, "event for an unknown arena; dropped"),
        }
    }
}

#[allow(clippy::too_many_arguments)] // the loop's state, passed as it is
fn on_peers(
    bus: &Bus,
    keys: &Keys,
    arenas: &mut [ArenaAgent],
    shared: &Shared,
    now_us: u64,
    key: &str,
    batch: &PeerBatch,
    out: &mut Outbox,
) {
    let Some(from) = bus.from_agent(keys, key, batch.from, shared.task.agents) else {
        return;
    };
    if from == shared.id {
        return bus.refuse(key, "a neighbour with this agent's own id");
    }
    for item in &batch.items {
        match arenas.get_mut(usize::from(item.arena)) {
            Some(a) => a.on_peer(shared, now_us, from, item, out),
            None => tracing::warn!(
                from,
                arena = item.arena,
                "peer item for an unknown arena; dropped"
            ),
        }
    }
}

async fn flush(bus: &Bus, keys: &Keys, id: AgentId, out: &mut Outbox) -> Result<()> {
    // Peers first: a release should reach a neighbour before the world can wake it.
    for (to, items) in std::mem::take(&mut out.peers) {
        bus.put(
            &keys.agent_from_peer(to, id),
            &PeerBatch { from: id, items },
        )
        .await?;
    }
    if !out.world.is_empty() {
        let replies = std::mem::take(&mut out.world);
        bus.put(
            &keys.world_from_agent(id),
            &AgentToWorld { agent: id, replies },
        )
        .await?;
    }
    Ok(())
}
