//! A toy swarm driving the real [`LockAgent`]s: its state, the events enabled in it, and their
//! effects.
//!
//! Each agent has a few moves to make in order. Its driver (this model) begins an attempt at the
//! next move whenever the lock lets it, runs Algorithm 1 on the `Check` ("commit iff the proposed
//! setpoint conflicts with no granted one"), counts a committed or blocked move as done and
//! retries any other abort. What it does about a lost neighbour is the scope's [`LostRule`]: one
//! it bypasses is not requested, and Algorithm 1 then also checks the proposal against every
//! setpoint of its claim.
//!
//! Time: every agent has its own clock, which jumps to the agent's next deadline when that fires
//! (nothing in the lock depends on time between deadlines, so nothing is lost). The clocks are
//! unrelated but for the one real-time fact the protocol assumes, the lease relation: a
//! granter's freeze outlasts the validity of the grant it backs, so it may lapse only once the
//! attempt it backs is no longer live at its requester. Message delays are unbounded.

use swarmbridge_lock::{
    AbortReason, AgentId, LockAgent, LockConfig, LockMessage, MustWait, Neighbourhood, Output,
};

use super::fingerprint::fingerprint;
use super::scope::{Channels, Faults, LostRule, Pos, Sabotage, Scope, conflict};

/// Grant validity and freeze lease of every toy agent, in clock units.
const CONFIG: LockConfig = LockConfig {
    grant_validity_us: 10,
    freeze_lease_us: 15,
};

/// A message in flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Envelope {
    /// Sender.
    pub from: AgentId,
    /// Receiver.
    pub to: AgentId,
    /// The message.
    pub message: LockMessage<Pos>,
}

/// One nondeterministic step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Event {
    /// Deliver a message.
    Deliver(Envelope),
    /// Deliver a message and keep a copy in flight.
    Duplicate(Envelope),
    /// Lose a message.
    Drop(Envelope),
    /// An agent starts an attempt at its next move.
    Begin(AgentId),
    /// An agent's driver runs Algorithm 1 on its `Check` and resolves.
    Resolve(AgentId),
    /// An agent's next deadline fires.
    Tick(AgentId),
    /// An agent crashes.
    Crash(AgentId),
    /// Liveliness tells `observer` that crashed `lost` is gone.
    Notice {
        /// Who is told.
        observer: AgentId,
        /// Who is gone.
        lost: AgentId,
    },
    /// Liveliness wrongly tells `observer` that live `lost` is gone.
    FalseLoss {
        /// Who is told.
        observer: AgentId,
        /// Who is wrongly reported.
        lost: AgentId,
    },
    /// Sabotage: an agent applies its next move while frozen.
    Rogue(AgentId),
}

impl Event {
    /// Whether the event is a fault (or a sabotage) rather than something that happens anyway.
    pub fn is_fault(&self) -> bool {
        matches!(
            self,
            Self::Duplicate(_)
                | Self::Drop(_)
                | Self::Crash(_)
                | Self::FalseLoss { .. }
                | Self::Rogue(_)
        )
    }
}

/// What is left of the faults (and of the sabotage) in a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Spare([u8; 5]);

impl Spare {
    /// Whether at least as much of every fault is left as in `other`: every run with `other`
    /// left is a run with this left.
    pub fn covers(self, other: Spare) -> bool {
        self.0
            .iter()
            .zip(other.0)
            .all(|(&mine, theirs)| mine >= theirs)
    }
}

/// One toy agent: its lock and its driver's state.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Agent {
    /// The real state machine under test.
    pub lock: LockAgent<Pos>,
    /// This agent's clock.
    pub clock: u64,
    /// Index of the next move to make.
    pub next_move: usize,
    /// Attempts made so far.
    pub attempts: u8,
    /// Stopped for good.
    pub crashed: bool,
    /// The grants of the `Check` the driver has yet to resolve.
    pub check: Option<Vec<(AgentId, Pos)>>,
    /// Where the agent really is headed: its lock's setpoint, unless sabotaged.
    pub actual: Pos,
    /// Moves committed.
    pub commits: u8,
    /// Neighbours reported lost and not heard from since, one bit per id (kept by drivers whose
    /// rule looks at it).
    pub lost: u8,
    /// The lost neighbours the live attempt bypasses, one bit per id.
    pub bypassed: u8,
}

/// The bit of agent `id` in a set of agents.
pub fn bit(id: AgentId) -> u8 {
    1 << id
}

/// The whole toy swarm: agents, network, liveliness reports, what is left of the faults.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct World {
    /// By id.
    pub agents: Vec<Agent>,
    /// Messages in flight, by (sender, receiver) and in sending order within a pair.
    pub flight: Vec<Envelope>,
    /// Liveliness reports of crashes not yet delivered: (observer, lost).
    pub notices: Vec<(AgentId, AgentId)>,
    /// Faults still available in this run.
    pub budget: Faults,
    /// Whether the `MoveWhileFrozen` sabotage has been spent.
    pub rogue_spent: bool,
    /// Commits made while bypassing a lost neighbour, along the run that first reached this world:
    /// a statistic of the run, not part of the world (its fingerprint leaves it out).
    pub bypassing_commits: u32,
}

impl World {
    /// The initial world of `scope`.
    pub fn new(scope: &Scope) -> Self {
        let agents = (0..scope.agents())
            .map(|id| {
                let start = scope.start[usize::from(id)];
                Agent {
                    lock: LockAgent::new(id, CONFIG, start).expect("the toy config is valid"),
                    clock: 0,
                    next_move: 0,
                    attempts: 0,
                    crashed: false,
                    check: None,
                    actual: start,
                    commits: 0,
                    lost: 0,
                    bypassed: 0,
                }
            })
            .collect();
        Self {
            agents,
            flight: Vec::new(),
            notices: Vec::new(),
            budget: scope.faults,
            rogue_spent: false,
            bypassing_commits: 0,
        }
    }

    /// Agent `id`'s clock.
    pub fn now(&self, id: AgentId) -> u64 {
        self.agent(id).clock
    }

    /// Agent `id`.
    pub fn agent(&self, id: AgentId) -> &Agent {
        &self.agents[usize::from(id)]
    }

    /// The fingerprint of everything but what is left of the faults.
    pub fn core_fingerprint(&self) -> u128 {
        fingerprint(&(&self.agents, &self.flight, &self.notices))
    }

    /// What is left of the faults.
    pub fn spare(&self) -> Spare {
        let b = &self.budget;
        Spare([
            b.drops,
            b.duplicates,
            b.crashes,
            b.false_losses,
            u8::from(!self.rogue_spent),
        ])
    }

    /// Every event enabled in this world.
    pub fn events(&self, scope: &Scope) -> Vec<Event> {
        let mut events = Vec::new();
        self.message_events(scope, &mut events);
        events.extend(
            self.notices
                .iter()
                .map(|&(observer, lost)| Event::Notice { observer, lost }),
        );
        for id in (0..scope.agents()).filter(|&id| !self.agent(id).crashed) {
            if self.may_begin(scope, id) {
                events.push(Event::Begin(id));
            }
            if self.agent(id).check.is_some() {
                events.push(Event::Resolve(id));
            }
            if self.tick_allowed(scope, id) {
                events.push(Event::Tick(id));
            }
            if self.budget.crashes > 0 {
                events.push(Event::Crash(id));
            }
            if self.budget.false_losses > 0 {
                let live = scope.neighbours(id).filter(|&n| !self.agent(n).crashed);
                events.extend(live.map(|lost| Event::FalseLoss { observer: id, lost }));
            }
            if self.may_rogue(scope, id) {
                events.push(Event::Rogue(id));
            }
        }
        events
    }

    /// Deliveries (and losses and duplicates) of every message the channel lets through next.
    fn message_events(&self, scope: &Scope, events: &mut Vec<Event>) {
        let overtaking = match scope.channels {
            Channels::Fifo => 0,
            Channels::Overtaking(k) => k,
        };
        let mut ahead = 0; // messages ahead of this one on its pair
        for (i, e) in self.flight.iter().enumerate() {
            let pair = |f: &Envelope| (f.from, f.to);
            ahead = if i > 0 && pair(&self.flight[i - 1]) == pair(e) {
                ahead + 1
            } else {
                0
            };
            // An identical message further ahead gives the same successors.
            if ahead > overtaking || self.flight[i - ahead..i].contains(e) {
                continue;
            }
            events.push(Event::Deliver(*e));
            if self.budget.duplicates > 0 {
                events.push(Event::Duplicate(*e));
            }
            if self.budget.drops > 0 {
                events.push(Event::Drop(*e));
            }
        }
    }

    /// The driver may start an attempt: a move is left, the attempt budget is not spent, the
    /// last `Check` is resolved, the lock agrees and no lost neighbour holds it back.
    fn may_begin(&self, scope: &Scope, id: AgentId) -> bool {
        self.would_begin(scope, id) && self.neighbourhood(scope, id, scope.lost).is_ok()
    }

    /// Whether the driver would start an attempt if no neighbour were lost.
    pub fn would_begin(&self, scope: &Scope, id: AgentId) -> bool {
        let agent = self.agent(id);
        scope.target(id, agent.next_move).is_some()
            && scope.attempts.is_none_or(|most| agent.attempts < most)
            && agent.check.is_none()
            && agent.lock.may_begin(self.now(id))
    }

    /// Agent `id`'s neighbours for its next attempt under `rule`.
    pub fn neighbourhood(
        &self,
        scope: &Scope,
        id: AgentId,
        rule: LostRule,
    ) -> Result<Neighbourhood, MustWait> {
        let agent = self.agent(id);
        let lost = |n: AgentId| agent.lost & bit(n) != 0;
        agent
            .lock
            .neighbourhood(scope.neighbours(id), lost, |me, n| rule.may_bypass(me, n))
    }

    /// Agent `id` has a deadline, time passes, and letting its clock reach that deadline lapses
    /// no freeze whose attempt is still live at its requester (the lease relation), unless
    /// sabotaged.
    pub fn tick_allowed(&self, scope: &Scope, id: AgentId) -> bool {
        let agent = self.agent(id);
        let Some(deadline) = agent.lock.next_deadline().filter(|_| scope.faults.timeouts) else {
            return false;
        };
        let now = agent.clock.max(deadline);
        scope.sabotage == Some(Sabotage::FreezeLapsesEarly)
            || agent
                .lock
                .freezes(agent.clock)
                .filter(|&(_, until)| until <= now)
                .all(|(attempt, _)| {
                    let requester = self.agent(attempt.agent);
                    requester.crashed || requester.lock.live_attempt() != Some(attempt)
                })
    }

    fn may_rogue(&self, scope: &Scope, id: AgentId) -> bool {
        let agent = self.agent(id);
        scope.sabotage == Some(Sabotage::MoveWhileFrozen)
            && !self.rogue_spent
            && !agent.lock.may_change_setpoint(self.now(id))
            && scope.target(id, agent.next_move).is_some()
    }

    /// The world after `event` (which must be enabled).
    pub fn apply(&self, scope: &Scope, event: Event) -> Self {
        let mut next = self.clone();
        match event {
            Event::Deliver(e) => {
                next.take(e);
                next.deliver(scope, e);
            }
            Event::Duplicate(e) => {
                next.budget.duplicates -= 1;
                next.deliver(scope, e);
            }
            Event::Drop(e) => {
                next.budget.drops -= 1;
                next.take(e);
            }
            Event::Begin(id) => next.begin(scope, id),
            Event::Resolve(id) => next.resolve(scope, id),
            Event::Tick(id) => {
                let agent = &mut next.agents[usize::from(id)];
                let deadline = agent
                    .lock
                    .next_deadline()
                    .expect("tick is enabled by a deadline");
                agent.clock = agent.clock.max(deadline);
                let out = agent.lock.tick(agent.clock);
                next.absorb(scope, id, out);
            }
            Event::Crash(id) => next.crash(scope, id),
            Event::Notice { observer, lost } => {
                next.notices.retain(|&n| n != (observer, lost));
                next.lose(scope, observer, lost);
            }
            Event::FalseLoss { observer, lost } => {
                next.budget.false_losses -= 1;
                next.lose(scope, observer, lost);
            }
            Event::Rogue(id) => {
                next.rogue_spent = true;
                let agent = &mut next.agents[usize::from(id)];
                agent.actual = scope.target(id, agent.next_move).expect("rogue is enabled");
                agent.next_move += 1;
            }
        }
        next.restart_idle_clocks();
        next
    }

    /// A lock that holds no deadline holds no time at all, so its behaviour does not depend on
    /// where its clock stands: restarting such an agent's clock at zero merges worlds that differ
    /// only in that (an exact symmetry, shifting all its later times), which keeps timeouts
    /// tractable.
    fn restart_idle_clocks(&mut self) {
        for agent in &mut self.agents {
            if agent.lock.next_deadline().is_none() {
                agent.clock = 0;
            }
        }
    }

    fn take(&mut self, e: Envelope) {
        let at = self
            .flight
            .iter()
            .position(|f| *f == e)
            .expect("the message is in flight");
        self.flight.remove(at);
    }

    fn deliver(&mut self, scope: &Scope, e: Envelope) {
        let now = self.now(e.to);
        let agent = &mut self.agents[usize::from(e.to)];
        agent.lost &= !bit(e.from);
        let out = agent.lock.handle(now, e.from, e.message);
        self.absorb(scope, e.to, out);
    }

    fn begin(&mut self, scope: &Scope, id: AgentId) {
        let now = self.now(id);
        let hood = self
            .neighbourhood(scope, id, scope.lost)
            .expect("begin is enabled only when no lost neighbour holds it back");
        let agent = &mut self.agents[usize::from(id)];
        let target = scope.target(id, agent.next_move).expect("begin is enabled");
        agent.attempts += 1;
        agent.bypassed = hood.bypassed.iter().fold(0, |set, &n| set | bit(n));
        let out = agent
            .lock
            .begin(now, target, hood.requested)
            .expect("begin is enabled only when the lock may begin");
        self.absorb(scope, id, out);
    }

    fn crash(&mut self, scope: &Scope, id: AgentId) {
        self.budget.crashes -= 1;
        let agent = &mut self.agents[usize::from(id)];
        agent.crashed = true;
        agent.check = None;
        agent.attempts = 0;
        agent.lost = 0;
        agent.bypassed = 0;
        // A crashed agent never acts again and is observed only through its setpoint, so its
        // lock's other state is replaced by a canonical one: worlds that differ only there merge.
        let setpoint = agent.lock.setpoint();
        agent.lock = LockAgent::new(id, CONFIG, setpoint).expect("the toy config is valid");
        self.flight.retain(|e| e.to != id);
        self.notices.retain(|&(observer, _)| observer != id);
        let live: Vec<AgentId> = scope
            .neighbours(id)
            .filter(|&n| !self.agent(n).crashed)
            .collect();
        self.notices
            .extend(live.into_iter().map(|observer| (observer, id)));
        self.notices.sort_unstable();
    }

    fn lose(&mut self, scope: &Scope, observer: AgentId, lost: AgentId) {
        let now = self.now(observer);
        let agent = &mut self.agents[usize::from(observer)];
        if scope.lost != LostRule::Request {
            agent.lost |= bit(lost);
        }
        let out = agent.lock.neighbour_lost(now, lost);
        self.absorb(scope, observer, out);
    }

    /// Runs the model's Algorithm 1 on agent `id`'s `Check` and resolves with its verdict.
    fn resolve(&mut self, scope: &Scope, id: AgentId) {
        let now = self.now(id);
        let agent = &mut self.agents[usize::from(id)];
        let grants = agent.check.take().expect("resolve is enabled by a check");
        let proposed = scope
            .target(id, agent.next_move)
            .expect("a check is for a move");
        let mut bypassed = (0..scope.agents()).filter(|&n| agent.bypassed & bit(n) != 0);
        // A claim is never dropped, so a bypassed neighbour's cannot go missing; if it did, no
        // commit.
        let clear_of_bypassed = bypassed.all(|n| {
            let claim = agent.lock.claim(n);
            claim.is_some_and(|c| c.setpoints().all(|s| !conflict(proposed, s)))
        });
        let safe = clear_of_bypassed && grants.iter().all(|&(_, g)| !conflict(proposed, g));
        let out = agent.lock.resolve(now, safe);
        let committed = out.iter().any(|o| matches!(o, Output::Committed { .. }));
        self.absorb(scope, id, out);
        if safe && !committed && scope.sabotage == Some(Sabotage::CommitOnExpiredGrant) {
            let agent = &mut self.agents[usize::from(id)];
            agent.actual = proposed;
            agent.next_move += 1;
        }
    }

    /// The driver of agent `id` carries out the lock's outputs.
    fn absorb(&mut self, scope: &Scope, id: AgentId, outputs: Vec<Output<Pos>>) {
        for output in outputs {
            match output {
                Output::Send { to, message } => {
                    if !self.agent(to).crashed {
                        self.flight.push(Envelope {
                            from: id,
                            to,
                            message,
                        });
                    }
                }
                Output::Check { grants, .. } => self.agents[usize::from(id)].check = Some(grants),
                Output::Committed { setpoint, .. } => {
                    let agent = &mut self.agents[usize::from(id)];
                    let bypassing = agent.bypassed != 0;
                    agent.actual = setpoint;
                    agent.next_move += 1;
                    agent.commits += 1;
                    agent.check = None;
                    agent.bypassed = 0;
                    self.bypassing_commits += u32::from(bypassing);
                }
                Output::Aborted { reason, .. } => {
                    let agent = &mut self.agents[usize::from(id)];
                    if reason == AbortReason::Blocked {
                        agent.next_move += 1;
                    }
                    let keeps_expired_check = reason == AbortReason::Timeout
                        && scope.sabotage == Some(Sabotage::CommitOnExpiredGrant);
                    if !keeps_expired_check {
                        agent.check = None;
                        agent.bypassed = 0;
                    }
                }
            }
        }
        if !scope.deferred_resolve && self.agent(id).check.is_some() {
            self.resolve(scope, id);
        }
        // Stable: keeps the sending order within each pair.
        self.flight.sort_by_key(|e| (e.from, e.to));
    }
}
