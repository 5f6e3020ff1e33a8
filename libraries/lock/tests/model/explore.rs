//! Breadth-first exploration of every interleaving of a [`Scope`], checking the lock's properties
//! in every reachable world.
//!
//! Two worlds that differ only in what is left of the fault budget are not both explored when one
//! has at least as much of every fault left: its runs include the other's. Properties do not look
//! at the budget, and "nobody is left waiting" is checked wherever nothing but a fault can happen,
//! so this loses nothing.

use std::collections::VecDeque;
use std::fmt;

use swarmbridge_lock::AgentId;

use super::fingerprint::FingerprintMap;
use super::scope::{Faults, LostRule, Scope, conflict};
use super::world::{Event, Spare, World};

/// The properties checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Property {
    /// Two neighbours' setpoints conflict.
    Safety,
    /// An agent's claim on a neighbour excludes where that neighbour is.
    ClaimSound,
    /// An agent holds a live attempt while frozen for a neighbour.
    RolesExclusive,
    /// A waiting agent is not released by time alone: its wait depends on another's message.
    BoundedWait,
    /// Nothing but a fault can happen, and an agent still waits.
    NoDeadlock,
    /// A fault-free run ends with a move unresolved, or with no commit though a move was safe.
    Progress,
    /// Nothing but a fault can happen, and an agent that would begin its next move is held back
    /// by lost neighbours that the safe rule would bypass (the strict rule's stall).
    Stall,
}

/// A property violated, with the run that violates it.
pub struct Violation {
    /// Which property.
    pub property: Property,
    /// What exactly.
    pub detail: String,
    /// The events from the initial world (a shortest such run).
    pub trace: Vec<Event>,
    /// The violating world.
    pub world: World,
}

impl fmt::Debug for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{:?}: {}", self.property, self.detail)?;
        for (step, event) in self.trace.iter().enumerate() {
            writeln!(f, "  {step:>3}. {event:?}")?;
        }
        write!(f, "{:#?}", self.world)
    }
}

/// What an exhaustive exploration covered.
#[derive(Debug, Clone, Copy)]
pub struct Report {
    /// Distinct worlds explored.
    pub states: usize,
    /// Steps taken (edges of the state graph).
    pub transitions: usize,
    /// Worlds where nothing but a fault can happen.
    pub quiescent: usize,
    /// Length of the longest shortest run.
    pub depth: usize,
    /// Fewest and most commits in a quiescent world.
    pub commits: (u8, u8),
    /// Steps in which an agent commits a move while bypassing a lost neighbour.
    pub bypassing_commits: usize,
    /// Quiescent worlds in which an agent that would begin its next move waits for a lost
    /// neighbour that it may not bypass (a lower id, or one it never heard from).
    pub held_back: usize,
}

/// A visited world: what was left of the faults, and how it was first reached.
struct Visit {
    spare: Spare,
    from: Option<(Place, Event)>,
}

/// Where a visit is recorded: the world's core fingerprint and its index among that core's visits.
type Place = (u128, usize);

type Seen = FingerprintMap<Vec<Visit>>;

type Found = (Property, String);

/// Explores every interleaving of `scope`: the first violation found, on a shortest run, or what
/// was covered.
pub fn explore(scope: &Scope) -> Result<Report, Box<Violation>> {
    let start = World::new(scope);
    let mut seen = Seen::default();
    let start_place = (start.core_fingerprint(), 0);
    seen.insert(
        start_place.0,
        vec![Visit {
            spare: start.spare(),
            from: None,
        }],
    );
    let fail = |seen: &Seen, at: Place, world: &World, (property, detail): Found| {
        let trace = trace(seen, at);
        Box::new(Violation {
            property,
            detail,
            trace,
            world: world.clone(),
        })
    };
    check_world(scope, &start).map_err(|found| fail(&seen, start_place, &start, found))?;
    let mut report = Report {
        states: 0,
        transitions: 0,
        quiescent: 0,
        depth: 0,
        commits: (u8::MAX, 0),
        bypassing_commits: 0,
        held_back: 0,
    };
    let mut queue = VecDeque::from([(start, start_place, 0)]);
    while let Some((world, place, depth)) = queue.pop_front() {
        report.states += 1;
        report.depth = report.depth.max(depth);
        let events = world.events(scope);
        if events.iter().all(Event::is_fault) {
            report.quiescent += 1;
            let commits = world.agents.iter().map(|a| a.commits).sum();
            report.commits = (report.commits.0.min(commits), report.commits.1.max(commits));
            let held = |id| !world.agent(id).crashed && world.would_begin(scope, id);
            if (0..scope.agents()).any(held) {
                report.held_back += 1;
            }
            let checked = check_quiescent(scope, &world, events.is_empty());
            checked.map_err(|found| fail(&seen, place, &world, found))?;
        }
        for event in events {
            report.transitions += 1;
            let next = world.apply(scope, event);
            if next.bypassing_commits > world.bypassing_commits {
                report.bypassing_commits += 1;
            }
            let (core, spare) = (next.core_fingerprint(), next.spare());
            let visits = seen.entry(core).or_default();
            if visits.iter().any(|v| v.spare.covers(spare)) {
                continue;
            }
            visits.push(Visit {
                spare,
                from: Some((place, event)),
            });
            let next_place = (core, visits.len() - 1);
            check_world(scope, &next).map_err(|found| fail(&seen, next_place, &next, found))?;
            queue.push_back((next, next_place, depth + 1));
        }
    }
    Ok(report)
}

/// What random runs covered.
#[derive(Debug, Clone, Copy)]
pub struct Walks {
    /// Steps over all runs.
    pub steps: usize,
    /// Fewest and most commits at the end of a run.
    pub commits: (u8, u8),
}

/// Runs `scope` `runs` times from its initial world, each time choosing every event at random
/// (seeded, so reproducible) until nothing is left to happen, checking the same properties as
/// [`explore`] in every world passed: for scopes too big to explore exhaustively.
pub fn walk(scope: &Scope, seed: u64, runs: usize) -> Result<Walks, Box<Violation>> {
    let mut random = SplitMix(seed);
    let mut walks = Walks {
        steps: 0,
        commits: (u8::MAX, 0),
    };
    for _ in 0..runs {
        let mut world = World::new(scope);
        let mut trace = Vec::new();
        let fail = |trace: &[Event], world: &World, (property, detail): Found| {
            Box::new(Violation {
                property,
                detail,
                trace: trace.to_vec(),
                world: world.clone(),
            })
        };
        loop {
            check_world(scope, &world).map_err(|found| fail(&trace, &world, found))?;
            let events = world.events(scope);
            if events.iter().all(Event::is_fault) {
                let checked = check_quiescent(scope, &world, events.is_empty());
                checked.map_err(|found| fail(&trace, &world, found))?;
            }
            let Some(event) = random.choose(events) else {
                break;
            };
            trace.push(event);
            world = world.apply(scope, event);
        }
        walks.steps += trace.len();
        let commits = world.agents.iter().map(|a| a.commits).sum();
        walks.commits = (walks.commits.0.min(commits), walks.commits.1.max(commits));
    }
    Ok(walks)
}

/// A small seeded generator (SplitMix64): the walks need reproducibility, not quality.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// One of `events`: a fault one time in sixteen and a deadline one time in eight (when there
    /// are others to choose from), so that runs get far before everything has timed out.
    fn choose(&mut self, events: Vec<Event>) -> Option<Event> {
        let (faults, rest): (Vec<Event>, Vec<Event>) =
            events.into_iter().partition(Event::is_fault);
        let (ticks, steps): (Vec<Event>, Vec<Event>) =
            rest.into_iter().partition(|e| matches!(e, Event::Tick(_)));
        let roll = self.next() % 16;
        let preferred = match roll {
            0 => [&faults, &ticks, &steps],
            1 | 2 => [&ticks, &steps, &faults],
            _ => [&steps, &ticks, &faults],
        };
        let events = preferred.into_iter().find(|e| !e.is_empty())?;
        let at = self.next() % u64::try_from(events.len()).ok()?;
        events.get(usize::try_from(at).ok()?).copied()
    }
}

/// The invariants of every reachable world.
fn check_world(scope: &Scope, world: &World) -> Result<(), Found> {
    for &(a, b) in &scope.edges {
        let (pa, pb) = (world.agent(a).actual, world.agent(b).actual);
        if conflict(pa, pb) {
            return Err((
                Property::Safety,
                format!("agents {a} at {pa} and {b} at {pb} conflict"),
            ));
        }
    }
    for (id, agent) in (0..).zip(&world.agents).filter(|(_, a)| !a.crashed) {
        // A claim must hold on a neighbour that cannot move without this agent's grant, that is,
        // one that may not bypass it; a neighbour that may has moved without telling.
        let bound = agent
            .lock
            .claims()
            .filter(|&(peer, _)| !scope.lost.may_bypass(peer, id));
        for (peer, claim) in bound {
            let there = world.agent(peer).lock.setpoint();
            if !claim.setpoints().any(|s| s == there) {
                let detail = format!("agent {id} claims {claim:?} for {peer}, which is at {there}");
                return Err((Property::ClaimSound, detail));
            }
        }
        let frozen = !agent.lock.may_change_setpoint(agent.clock);
        if agent.lock.live_attempt().is_some() && frozen {
            return Err((
                Property::RolesExclusive,
                format!("agent {id} is mid-attempt and frozen"),
            ));
        }
    }
    if scope.faults.timeouts
        && let Some(id) = (0..scope.agents()).find(|&id| !released_by_time(scope, world, id))
    {
        return Err((
            Property::BoundedWait,
            format!("agent {id} waits on a message"),
        ));
    }
    Ok(())
}

/// Whether agent `id`, if it waits at all, stops waiting when only time passes (deadlines fire,
/// no message is delivered): no wait depends on another agent's goodwill.
fn released_by_time(scope: &Scope, world: &World, id: AgentId) -> bool {
    let waits = |w: &World| !w.agent(id).crashed && w.agent(id).lock.next_deadline().is_some();
    if !waits(world) || world.tick_allowed(scope, id) {
        return true;
    }
    let mut world = world.clone();
    // Every tick removes a deadline and adds none, so this ends.
    while waits(&world) {
        let ticker =
            (0..scope.agents()).find(|&a| !world.agent(a).crashed && world.tick_allowed(scope, a));
        let Some(ticker) = ticker else {
            return false;
        };
        world = world.apply(scope, Event::Tick(ticker));
    }
    true
}

/// What must hold where nothing but a fault can happen (`terminal`: not even a fault).
fn check_quiescent(scope: &Scope, world: &World, terminal: bool) -> Result<(), Found> {
    for (id, agent) in (0..).zip(&world.agents).filter(|(_, a)| !a.crashed) {
        if agent.lock.next_deadline().is_some() || agent.check.is_some() {
            return Err((Property::NoDeadlock, format!("agent {id} is left waiting")));
        }
        // Quiescent, so an agent that would begin is held back by a lost neighbour.
        if world.would_begin(scope, id) && world.neighbourhood(scope, id, LostRule::Bypass).is_ok()
        {
            let detail = format!("agent {id} waits for lost neighbours it may bypass");
            return Err((Property::Stall, detail));
        }
    }
    if !terminal || scope.faults != Faults::NONE {
        return Ok(());
    }
    for (id, agent) in world.agents.iter().enumerate() {
        if agent.next_move < scope.moves[id].len() {
            return Err((Property::Progress, format!("agent {id} gave up a move")));
        }
    }
    let commits: u32 = world.agents.iter().map(|a| u32::from(a.commits)).sum();
    if commits == 0 && (0..scope.agents()).any(|a| scope.first_move_safe(a)) {
        return Err((
            Property::Progress,
            "no commit although a move was safe".into(),
        ));
    }
    Ok(())
}

/// The events from the initial world to the visit at `at`.
fn trace(seen: &Seen, mut at: Place) -> Vec<Event> {
    let mut events = Vec::new();
    while let Some((from, event)) = seen.get(&at.0).and_then(|visits| visits[at.1].from) {
        events.push(event);
        at = from;
    }
    events.reverse();
    events
}
