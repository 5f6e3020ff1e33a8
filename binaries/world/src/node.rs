//! The world process's I/O shell: Zenoh in, [`ArenaRunner`]s in the middle, Zenoh out.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use swarmbridge_bus::{Bus, Inbox};
use swarmbridge_dashboard::RunSummary;
use swarmbridge_experiment::{Clock, Curriculum, CurriculumState, Demonstrations, Experiment};
use swarmbridge_protocol::keys::Keys;
use swarmbridge_protocol::learning::{Pace, Progress};
use swarmbridge_protocol::lock::AgentId;
use swarmbridge_protocol::swarm::{
    AgentToWorld, ArenaEvent, Control, EpisodeReport, Report, WorldToAgent,
};
use swarmbridge_sim::recording::Header;
use swarmbridge_task::arena::Arena;
use swarmbridge_uav::Design;

use crate::liveness::Liveness;
use crate::recorder::{RecordTo, Recorder};
use crate::runner::{ArenaRunner, advance_lockstep};

/// How long the world waits for every agent to appear before giving up.
const STARTUP_TIMEOUT: Duration = Duration::from_secs(60);
/// A world held by its learner's pace this long says so in its log (and again after as long).
const HELD_LONG: Duration = Duration::from_secs(10);
/// How often a held world repeats its unchanged progress to the learner.
const PROGRESS_REPEAT: Duration = Duration::from_millis(500);

/// Runs an experiment's arenas to completion over the bus, recording them if asked, and writes
/// the summary of every episode to `result` (the fields of `swarmbridge run --json`) if given.
/// With `curriculum` (a training's state file) and a curriculum in the experiment, the arenas'
/// extent follows it.
pub async fn run(
    bus: &Bus,
    keys: &Keys,
    experiment: &Experiment,
    record: Option<&RecordTo>,
    result: Option<&Path>,
    curriculum: Option<&Path>,
) -> Result<()> {
    let n = experiment.task.agents;
    let model = experiment.model_config()?;
    let design = Design::new(model.clone())?;
    let mut runners = Vec::with_capacity(experiment.run.arenas);
    for a in 0..experiment.run.arenas {
        let arena =
            Arena::new(experiment.task.clone(), design.clone()).context("building an arena")?;
        let mut runner = ArenaRunner::new(a as u16, arena, experiment);
        if let Some(to) = record {
            runner.record(to.every);
        }
        runners.push(runner);
    }
    let mut curriculum = match curriculum {
        Some(path) if experiment.learning.curriculum.enabled() => {
            let c = Curriculum::new(
                experiment.learning.curriculum.clone(),
                experiment.task.clone(),
                CurriculumState::load(path)?,
            );
            let extent = c.extent();
            tracing::info!(level = c.state().level, ?extent, "curriculum");
            set_extents(&c, &mut runners)?;
            Some(Follow {
                curriculum: c,
                path,
                demonstrations: experiment.demonstrations(),
            })
        }
        _ => None,
    };
    let mut recorder = match record {
        Some(to) => {
            Some(Recorder::create(to, &Header::new(experiment, model, &design, to.every)).await?)
        }
        None => None,
    };

    let _token = bus.token(&keys.alive_world()).await?;
    let mut inbox = bus.subscribe::<AgentToWorld>(&keys.world_inbox()).await?;
    let mut control = bus.subscribe::<Control>(&keys.control()).await?;
    let mut alive = bus.watch(&keys.alive_agents()).await?;
    let mut pace = bus.subscribe::<Pace>(&keys.pace()).await?;
    let mut learner_alive = bus.watch(&keys.alive_learner()).await?;
    // Environment steps a training's learner lets us reach; `None`: nobody to wait for.
    let mut allowance: Option<u64> = None;

    // Wait for every agent's liveliness token: before that, its subscription may not be declared.
    let mut present = vec![false; n];
    let deadline = tokio::time::Instant::now() + STARTUP_TIMEOUT;
    while present.iter().any(|p| !p) {
        match tokio::time::timeout_at(deadline, alive.recv()).await {
            Ok(Some((key, up))) => {
                if let Some(i) = Keys::trailing_agent(&key)
                    .map(usize::from)
                    .filter(|&i| i < n)
                {
                    present[i] = up;
                }
            }
            Ok(None) => bail!("the Zenoh session closed during start-up"),
            Err(_) => {
                let missing: Vec<usize> = (0..n).filter(|&i| !present[i]).collect();
                bail!("agents {missing:?} did not appear within {STARTUP_TIMEOUT:?}");
            }
        }
    }
    tracing::info!(
        agents = n,
        arenas = runners.len(),
        "every agent is present; starting"
    );

    let started = Instant::now();
    let now_us = || started.elapsed().as_micros() as u64;
    let mut events: Vec<(AgentId, ArenaEvent)> = Vec::new();
    let mut reports = Vec::new();
    // Every episode's report, for `result`.
    let mut finished = Vec::new();
    let mut liveness = Liveness::new(n, experiment.run.reply_timeout_ms * 1000);
    let mut held_since: Option<Instant> = None;
    let mut last_held_log = Instant::now();
    // The progress last told to the learner while held, and when.
    let mut held_told: Option<(u64, Instant)> = None;

    let realtime = experiment.run.clock == Clock::Realtime;
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(
        design.dt() / experiment.run.realtime_speed,
    ));
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);

    for r in &mut runners {
        r.start(experiment, &mut events);
    }
    // Asked around every round, not only when the loop waits: with every agent released a round
    // needs no reply and flies the rest of the run at once, so a shutdown waiting in the inbox
    // would otherwise lose to `Done`.
    let shutdown_waiting =
        |control: &mut Inbox<Control>| matches!(control.try_recv(), Some((_, Control::Shutdown)));
    let mut stop = false;
    let agentless_timeout_us = experiment.run.agentless_timeout_ms.saturating_mul(1000);
    let mut agentless_told = false;
    loop {
        if stop || shutdown_waiting(&mut control) {
            tracing::info!("shutdown requested");
            return recorder.map_or(Ok(()), |r| r.finish(&mut runners));
        }
        let agentless = liveness.all_silent_since();
        if agentless.is_some() != agentless_told {
            agentless_told = agentless.is_some();
            if agentless_told {
                tracing::warn!(
                    agentless_timeout_ms = experiment.run.agentless_timeout_ms,
                    "every agent is gone; holding until one is back"
                );
            }
        }
        if let Some(since) = agentless
            && now_us().saturating_sub(since) >= agentless_timeout_us
        {
            if let Some(r) = recorder {
                r.finish(&mut runners)?;
            }
            let steps: u64 = runners.iter().map(ArenaRunner::decision_steps).sum();
            bail!(
                "every agent has been gone for {} ms: the run stops unfinished after {steps} \
                 decision steps ([run] agentless_timeout_ms)",
                experiment.run.agentless_timeout_ms
            );
        }
        // With nobody left to decide, lockstep holds rather than fly the rest of the run.
        if !realtime && agentless.is_none() {
            advance_lockstep(
                &mut runners,
                allowance,
                experiment,
                &mut events,
                &mut reports,
            );
            if shutdown_waiting(&mut control) {
                stop = true;
                continue;
            }
        }
        if let Some(r) = &mut recorder {
            r.write(&mut runners)?;
        }
        send_events(bus, keys, &mut events, &mut liveness, now_us()).await?;
        if !reports.is_empty() {
            if let Some(f) = &mut curriculum {
                f.follow(&reports, &mut runners)?;
            }
            if result.is_some() {
                finished.extend_from_slice(&reports);
            }
            for message in Report::episodes(&reports) {
                bus.put(&keys.report(), &message).await?;
            }
            reports.clear();
        }
        if runners.iter().all(ArenaRunner::finished) {
            break;
        }
        let simulated: u64 = runners.iter().map(ArenaRunner::decision_steps).sum();
        if allowance.is_some_and(|a| simulated >= a) {
            // Said again while held: a progress lost under congestion must not hold us for good.
            if held_told
                .is_none_or(|(steps, at)| steps != simulated || at.elapsed() >= PROGRESS_REPEAT)
            {
                bus.put(
                    &keys.progress(),
                    &Progress {
                        env_steps: simulated,
                    },
                )
                .await?;
                held_told = Some((simulated, Instant::now()));
            }
            // Held most of the time in a training whose learner sets the pace: only a long hold
            // is news.
            let since = *held_since.get_or_insert_with(Instant::now);
            if since.elapsed() >= HELD_LONG && last_held_log.elapsed() >= HELD_LONG {
                tracing::warn!(simulated, ?allowance, held_for = ?since.elapsed(), "held by the learner's pace");
                last_held_log = Instant::now();
            }
        } else {
            held_since = None;
        }
        // In real time nothing waits for replies, so no reply times out.
        let wait_until = match agentless {
            Some(since) => Some(since.saturating_add(agentless_timeout_us)),
            None if realtime => None,
            None => liveness.next_deadline(),
        }
        .map(|us| started + Duration::from_micros(us));
        tokio::select! {
            _ = ticker.tick(), if realtime => {
                for r in &mut runners {
                    r.step_realtime(experiment, &mut events, &mut reports);
                }
            }
            message = inbox.recv() => {
                let Some((key, batch)) = message else { bail!("the Zenoh session closed") };
                apply(bus, keys, &mut runners, &key, &batch, &mut liveness, now_us());
                // Take every reply already here before advancing: one round serves them all.
                while let Some((key, batch)) = inbox.try_recv() {
                    apply(bus, keys, &mut runners, &key, &batch, &mut liveness, now_us());
                }
            }
            Some((_, p)) = pace.recv() => {
                allowance = Some(allowance.map_or(p.env_steps, |a| a.max(p.env_steps)));
            }
            Some((_, up)) = learner_alive.recv() => {
                // A learner that is gone paces nobody (its launcher decides what happens next).
                if !up {
                    allowance = None;
                }
            }
            change = alive.recv() => {
                if let Some((key, up)) = change
                    && let Some(i) = Keys::trailing_agent(&key).map(usize::from).filter(|&i| i < n)
                {
                    if !up {
                        tracing::warn!(agent = i, "agent lost (liveliness); releasing it");
                        liveness.lost(i, now_us());
                        release(&mut runners, i);
                    } else if liveness.back(i) {
                        // Back after a partition: its next events are the next decision step's.
                        tracing::info!(agent = i, "agent back (liveliness)");
                        for r in &mut runners {
                            r.set_responsive(i);
                        }
                    }
                }
            }
            command = control.recv() => {
                stop = matches!(command, Some((_, Control::Shutdown)) | None);
            }
            () = sleep_until(wait_until) => {
                for i in liveness.expire(now_us()) {
                    tracing::warn!(
                        agent = i,
                        reply_timeout_ms = experiment.run.reply_timeout_ms,
                        "agent silent; releasing it"
                    );
                    release(&mut runners, i);
                }
            }
        }
    }
    if let Some(r) = recorder {
        r.finish(&mut runners)?;
    }
    let steps: u64 = runners.iter().map(ArenaRunner::decision_steps).sum();
    let rate = steps as f64 / started.elapsed().as_secs_f64().max(1e-9);
    let counts = bus.counters().snapshot();
    let refused = counts.refused;
    // Messages per lockstep round tell how many world–agent exchanges a decision step took.
    tracing::info!(
        decision_steps = steps,
        rate,
        sent = counts.sent,
        received = counts.received,
        refused,
        "every episode has run"
    );
    if let Some(path) = result {
        let summary = RunSummary {
            experiment: experiment.name.clone(),
            refused_messages: refused,
            ..RunSummary::of(finished, rate)
        };
        summary
            .write_json(path)
            .with_context(|| format!("writing the result file {}", path.display()))?;
        tracing::info!(
            episodes = summary.episodes,
            coverage = summary.coverage_mean,
            safety_violations = summary.safety_violations,
            collisions = summary.collisions,
            result = %path.display(),
            "result written"
        );
    }
    // Before `Done`, so that a learner counts every step even if their transitions were lost.
    bus.put(&keys.progress(), &Progress { env_steps: steps })
        .await?;
    bus.put(
        &keys.report(),
        &Report::Done {
            decision_steps_per_s: rate,
            refused,
        },
    )
    .await?;
    Ok(())
}

/// A training's curriculum and where its state is kept.
struct Follow<'a> {
    curriculum: Curriculum,
    path: &'a Path,
    demonstrations: Demonstrations,
}

impl Follow<'_> {
    /// Counts the policy's own finished episodes and saves where the curriculum stands (its
    /// window too, for a resume); at a new level, sets the arenas' extents for their next episode.
    fn follow(&mut self, reports: &[EpisodeReport], runners: &mut [ArenaRunner]) -> Result<()> {
        let counted = self.curriculum.state().episodes;
        let mut advanced = false;
        for r in reports {
            if !self
                .demonstrations
                .includes(usize::from(r.arena), r.episode)
            {
                advanced |= self
                    .curriculum
                    .record(r.arena_side, r.target_band_top, r.coverage);
            }
        }
        let state = self.curriculum.state();
        if state.episodes != counted {
            state.save(self.path)?;
        }
        if advanced {
            let extent = self.curriculum.extent();
            tracing::info!(
                level = state.level,
                ?extent,
                own_episodes = state.episodes,
                "curriculum: the next level"
            );
            set_extents(&self.curriculum, runners)?;
        }
        Ok(())
    }
}

/// Sets every arena's extent for its next episode to the one the curriculum gives it.
fn set_extents(curriculum: &Curriculum, runners: &mut [ArenaRunner]) -> Result<()> {
    let arenas = runners.len();
    for (a, r) in runners.iter_mut().enumerate() {
        r.set_extent(curriculum.arena_extent(a, arenas))?;
    }
    Ok(())
}

async fn sleep_until(at: Option<Instant>) {
    match at {
        Some(t) => tokio::time::sleep_until(t.into()).await,
        None => std::future::pending().await,
    }
}

async fn send_events(
    bus: &Bus,
    keys: &Keys,
    events: &mut Vec<(AgentId, ArenaEvent)>,
    liveness: &mut Liveness,
    now_us: u64,
) -> Result<()> {
    if events.is_empty() {
        return Ok(());
    }
    let mut per_agent: BTreeMap<AgentId, Vec<ArenaEvent>> = BTreeMap::new();
    for (agent, event) in events.drain(..) {
        per_agent.entry(agent).or_default().push(event);
    }
    for (agent, events) in per_agent {
        liveness.asked(usize::from(agent), now_us);
        bus.put(&keys.agent_from_world(agent), &WorldToAgent { events })
            .await?;
    }
    Ok(())
}

fn apply(
    bus: &Bus,
    keys: &Keys,
    runners: &mut [ArenaRunner],
    key: &str,
    batch: &AgentToWorld,
    liveness: &mut Liveness,
    now_us: u64,
) {
    let n = runners.first().map_or(0, |r| r.arena().config().agents);
    let Some(agent) = bus.from_agent(keys, key, batch.agent, n).map(usize::from) else {
        return;
    };
    for reply in &batch.replies {
        match runners.get_mut(usize::from(reply.arena)) {
            Some(r) => {
                if !r.apply(agent, reply) {
                    tracing::debug!(
                        agent,
                        arena = reply.arena,
                        seq = reply.seq,
                        "stale reply ignored"
                    );
                }
            }
            None => tracing::warn!(
                agent,
                arena = reply.arena,
                "reply for an unknown arena; dropped"
            ),
        }
    }
    let still_owes = runners.iter().any(|r| r.waiting_for(agent));
    if liveness.heard(agent, now_us, still_owes) {
        tracing::info!(agent, "agent heard from again");
        for r in runners.iter_mut() {
            r.set_responsive(agent);
        }
    }
}

/// Stops waiting for `agent` in every arena: its UAV keeps its setpoint.
fn release(runners: &mut [ArenaRunner], agent: usize) {
    for r in runners.iter_mut() {
        r.release(agent);
    }
}
