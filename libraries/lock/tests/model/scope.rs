//! What one exhaustive check covers: the toy swarm, its network, the faults, a sabotage.

use swarmbridge_lock::AgentId;

/// A toy setpoint: a cell of a line.
pub type Pos = i8;

/// Whether two toy setpoints conflict (their sets would intersect): at distance ≤ 1.
pub fn conflict(a: Pos, b: Pos) -> bool {
    (i16::from(a) - i16::from(b)).abs() <= 1
}

/// How the network orders messages between one sender and one receiver (messages of different
/// pairs interleave freely in every mode).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channels {
    /// A FIFO queue per ordered pair: what one Zenoh session gives per publisher and priority.
    Fifo,
    /// A queue per ordered pair, but a message may overtake up to this many sent before it
    /// (different key expressions, routes, or a retransmission).
    Overtaking(usize),
}

/// Faults the explorer may inject, and how many of each per run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Faults {
    /// Messages lost.
    pub drops: u8,
    /// Messages delivered twice.
    pub duplicates: u8,
    /// Agents that crash: stop for good; their neighbours hear of it later, from liveliness.
    pub crashes: u8,
    /// Wrong liveliness reports: a live neighbour reported gone.
    pub false_losses: u8,
    /// Whether time passes, so that deadlines fire: validity and yield timeouts, freeze lapses.
    pub timeouts: bool,
}

impl Faults {
    /// No faults: every message is delivered once, nobody crashes, no deadline fires.
    pub const NONE: Faults = Faults {
        drops: 0,
        duplicates: 0,
        crashes: 0,
        false_losses: 0,
        timeouts: false,
    };

    /// One of everything, and time.
    pub const ALL: Faults = Faults {
        drops: 1,
        duplicates: 1,
        crashes: 1,
        false_losses: 1,
        timeouts: true,
    };
}

/// A deliberately broken variant, to show the checker can fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sabotage {
    /// A driver that moves once Algorithm 1 passes even if the lock has meanwhile timed the
    /// attempt out: it commits on expired grants.
    CommitOnExpiredGrant,
    /// A driver that applies its next move (once) while its setpoint is frozen by a grant.
    MoveWhileFrozen,
    /// Clocks that break the lease relation: a freeze may lapse while the attempt it backs is
    /// still live.
    FreezeLapsesEarly,
}

/// What a driver does about a neighbour that liveliness reports gone (DESIGN §9, "Lost
/// neighbour"). The drivers that keep a lost set forget an entry once a message from that
/// neighbour is delivered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LostRule {
    /// Request it anyway (the lock's own contract: a loss only aborts an attempt still waiting
    /// for its grant), so keep no lost set. The strict rule's runs are runs of this one, so it
    /// also checks the strict rule's safety.
    Request,
    /// Strict: begin no attempt while any neighbour is lost.
    Wait,
    /// The safe rule: bypass a lost neighbour if `swarmbridge_lock::may_bypass` allows it (a
    /// higher id) and a claim on it is held, else wait.
    Bypass,
    /// A negative control: bypass any lost neighbour a claim is held on.
    BypassAny,
}

impl LostRule {
    /// Whether `me` may go on without lost neighbour `lost`'s grant (given a claim on it).
    pub fn may_bypass(self, me: AgentId, lost: AgentId) -> bool {
        match self {
            Self::Request | Self::Wait => false,
            Self::Bypass => swarmbridge_lock::may_bypass(me, lost),
            Self::BypassAny => true,
        }
    }
}

/// One exhaustive check.
#[derive(Debug, Clone)]
pub struct Scope {
    /// Shown in reports.
    pub name: &'static str,
    /// Every agent's initial setpoint, conflict-free among neighbours.
    pub start: Vec<Pos>,
    /// Every agent's moves (target setpoints), in order.
    pub moves: Vec<Vec<Pos>>,
    /// Radio neighbours, as unordered pairs.
    pub edges: Vec<(AgentId, AgentId)>,
    /// Message ordering per pair.
    pub channels: Channels,
    /// Fault budget per run.
    pub faults: Faults,
    /// Attempts each agent may make per run. Faults need a bound (an agent next to a crashed one
    /// retries for ever); fault-free scopes run unbounded, so that a finite exploration proves
    /// that no run retries for ever.
    pub attempts: Option<u8>,
    /// Whether the driver may run Algorithm 1 at any later point after a `Check` (with messages,
    /// timeouts and crashes in between) rather than at once.
    pub deferred_resolve: bool,
    /// A broken variant, if any.
    pub sabotage: Option<Sabotage>,
    /// What drivers do about lost neighbours.
    pub lost: LostRule,
}

impl Scope {
    /// The number of agents.
    pub fn agents(&self) -> AgentId {
        AgentId::try_from(self.start.len()).expect("a toy swarm is small")
    }

    /// Whether `a` and `b` are radio neighbours.
    pub fn are_neighbours(&self, a: AgentId, b: AgentId) -> bool {
        self.edges
            .iter()
            .any(|&(x, y)| (x, y) == (a, b) || (y, x) == (a, b))
    }

    /// The radio neighbours of `a`.
    pub fn neighbours(&self, a: AgentId) -> impl Iterator<Item = AgentId> + '_ {
        (0..self.agents()).filter(move |&b| b != a && self.are_neighbours(a, b))
    }

    /// Agent `a`'s `index`-th move, if it has one.
    pub fn target(&self, a: AgentId, index: usize) -> Option<Pos> {
        self.moves[usize::from(a)].get(index).copied()
    }

    /// Whether agent `a`'s first move is safe in the initial configuration.
    pub fn first_move_safe(&self, a: AgentId) -> bool {
        self.target(a, 0).is_some_and(|m| {
            self.neighbours(a)
                .all(|b| !conflict(m, self.start[usize::from(b)]))
        })
    }
}
