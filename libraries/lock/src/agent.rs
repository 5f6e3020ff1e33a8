//! One agent's lock: requester and granter in one state machine, because the two roles must
//! exclude each other (an agent never holds a live attempt while its setpoint is frozen for a
//! neighbour).

use swarmbridge_protocol::lock::{AgentId, AttemptId, LockMessage, Priority, Setpoint};

use crate::attempt::Attempt;
use crate::peers::Peers;
use crate::{AbortReason, BeginError, Claim, ConfigError, LockConfig, Output};

/// The neighbour lock of one agent (DESIGN §5, Assumption 3), sans IO.
///
/// The lock owns the agent's setpoint: the only way to change it is an attempt that commits, so
/// a granter cannot move while frozen. Every call takes the caller's monotonic time `now_us`, first
/// lets whatever has expired by then expire, and returns the [`Output`]s the driver must act on.
/// The driver calls [`Self::tick`] at [`Self::next_deadline`]; being late is safe (every call
/// expires first), only slower.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct LockAgent<S = Setpoint> {
    id: AgentId,
    config: LockConfig,
    setpoint: S,
    /// The Lamport clock behind [`Priority::stamp`]: the largest stamp seen or issued.
    lamport: u64,
    next_seq: u32,
    /// The priority of the pending update, kept across retries until Algorithm 1 has decided it
    /// (commit or block) so that it ages and eventually wins.
    pending: Option<Priority>,
    attempt: Option<Attempt<S>>,
    /// After a denial: do not retry before the denier's older attempt is over.
    yielding: Option<Yield>,
    peers: Peers<S>,
}

/// A denial names the attempt that outranked ours. Retrying before hearing of it again (its
/// request, which freezes us, or its outcome) would only be denied again; `until` bounds the wait
/// at one validity period, after which that attempt can no longer commit anyway.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct Yield {
    holder: AttemptId,
    until: u64,
}

/// How a live attempt ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Verdict {
    Commit,
    Abort(AbortReason),
}

impl<S: Copy> LockAgent<S> {
    /// The lock of agent `id`, at `setpoint`, neither requesting nor frozen.
    pub fn new(id: AgentId, config: LockConfig, setpoint: S) -> Result<Self, ConfigError> {
        Ok(Self {
            id,
            config: config.validate()?,
            setpoint,
            lamport: 0,
            next_seq: 0,
            pending: None,
            attempt: None,
            yielding: None,
            peers: Peers::new(),
        })
    }

    /// This agent's id.
    pub fn id(&self) -> AgentId {
        self.id
    }

    /// The agent's committed setpoint.
    pub fn setpoint(&self) -> S {
        self.setpoint
    }

    /// The live attempt, if any.
    pub fn live_attempt(&self) -> Option<AttemptId> {
        self.attempt.as_ref().map(|a| a.id)
    }

    /// False while a lock this agent granted is live: its setpoint must not change.
    pub fn may_change_setpoint(&self, now_us: u64) -> bool {
        self.peers.freezes(now_us).next().is_none()
    }

    /// Whether [`Self::begin`] would start an attempt now.
    pub fn may_begin(&self, now_us: u64) -> bool {
        self.attempt.is_none() && self.refusal(now_us).is_none()
    }

    /// Starts an attempt to move to `proposed`: requests every one of `neighbours` (itself and
    /// repeats ignored). With no neighbours the attempt goes straight to `Check`.
    ///
    /// Refused while an attempt is live, while frozen (it would be a second role at once), while
    /// yielding to an older attempt that denied the last one, or once the attempt counter is spent.
    pub fn begin(
        &mut self,
        now_us: u64,
        proposed: S,
        neighbours: impl IntoIterator<Item = AgentId>,
    ) -> Result<Vec<Output<S>>, BeginError> {
        if self.attempt.is_some() {
            return Err(BeginError::AttemptLive);
        }
        if let Some(refusal) = self.refusal(now_us) {
            return Err(refusal);
        }
        let seq = self.next_seq;
        self.next_seq = seq.checked_add(1).ok_or(BeginError::AttemptsExhausted)?;
        let (id, lamport) = (self.id, &mut self.lamport);
        let priority = *self.pending.get_or_insert_with(|| {
            *lamport = lamport.saturating_add(1);
            Priority {
                stamp: *lamport,
                agent: id,
            }
        });
        let attempt = AttemptId { agent: id, seq };
        let neighbours = neighbours.into_iter().filter(|&n| n != id).collect();
        let valid_until = now_us.saturating_add(self.config.grant_validity_us);
        let mut live = Attempt::new(attempt, priority, proposed, valid_until, neighbours);
        let current = self.setpoint;
        let request = LockMessage::Request {
            attempt,
            priority,
            current,
            proposed,
        };
        let mut out: Vec<Output<S>> = live
            .neighbours()
            .map(|to| Output::Send {
                to,
                message: request,
            })
            .collect();
        out.extend(live.check_if_complete());
        self.attempt = Some(live);
        Ok(out)
    }

    /// Ends the attempt the last `Check` was for with Algorithm 1's verdict. It commits only if
    /// `commit` and the grants are still valid at `now_us` (else `Timeout`); either way every
    /// requested neighbour gets the outcome, which releases it. A resolve for an attempt that has
    /// already ended (preempted, timed out) does nothing.
    pub fn resolve(&mut self, now_us: u64, commit: bool) -> Vec<Output<S>> {
        let mut out = self.expire(now_us);
        if self.attempt.as_ref().is_some_and(|a| a.checking) {
            let verdict = if commit {
                Verdict::Commit
            } else {
                Verdict::Abort(AbortReason::Blocked)
            };
            self.conclude(verdict, &mut out);
        }
        out
    }

    /// Acts on `message` from neighbour `from` (as named by the transport). Stale, duplicate and
    /// inconsistent messages (an attempt not of the sender, or not of this agent) are ignored.
    pub fn handle(
        &mut self,
        now_us: u64,
        from: AgentId,
        message: LockMessage<S>,
    ) -> Vec<Output<S>> {
        let mut out = self.expire(now_us);
        match message {
            LockMessage::Request {
                attempt,
                priority,
                current,
                proposed,
            } => {
                if attempt.agent == from && priority.agent == from {
                    self.on_request(now_us, attempt, priority, current, proposed, &mut out);
                }
            }
            LockMessage::Grant { attempt, setpoint } => {
                self.on_grant(from, attempt, setpoint, &mut out)
            }
            LockMessage::Deny { attempt, holder } => {
                self.on_deny(now_us, from, attempt, holder, &mut out);
            }
            LockMessage::Outcome {
                attempt,
                committed: _,
                setpoint,
            } => {
                if attempt.agent == from {
                    self.peers.conclude(attempt, setpoint);
                }
            }
        }
        if self
            .yielding
            .is_some_and(|y| self.peers.has_heard(y.holder))
        {
            self.yielding = None;
        }
        out
    }

    /// Liveliness says neighbour `id` vanished: an attempt still waiting for its grant aborts now
    /// rather than at the validity deadline. Freezes granted to `id` stay until their lease runs
    /// out: liveliness can be wrong (a partition), and a requester that is in fact alive may still
    /// commit on that grant.
    pub fn neighbour_lost(&mut self, now_us: u64, id: AgentId) -> Vec<Output<S>> {
        let mut out = self.expire(now_us);
        if self.attempt.as_ref().is_some_and(|a| a.awaits(id)) {
            self.conclude(Verdict::Abort(AbortReason::NeighbourLost { id }), &mut out);
        }
        if self.yielding.is_some_and(|y| y.holder.agent == id) {
            self.yielding = None;
        }
        out
    }

    /// Lets whatever has expired by `now_us` expire: the live attempt's validity (`Timeout`), freeze
    /// leases, a yield.
    pub fn tick(&mut self, now_us: u64) -> Vec<Output<S>> {
        self.expire(now_us)
    }

    /// When [`Self::tick`] must next be called, if anything is waiting.
    pub fn next_deadline(&self) -> Option<u64> {
        let attempt = self.attempt.as_ref().map(|a| a.valid_until);
        let yielding = self.yielding.map(|y| y.until);
        [attempt, yielding, self.peers.next_deadline()]
            .into_iter()
            .flatten()
            .min()
    }

    /// The conservative view of every neighbour heard from: a requester it granted may be at its
    /// old or its proposed setpoint until its outcome arrives, even after the freeze lapsed.
    pub fn claims(&self) -> impl Iterator<Item = (AgentId, Claim<S>)> + '_ {
        self.peers.claims()
    }

    /// The conservative view of `neighbour`, if heard from (see [`Self::claims`]).
    pub fn claim(&self, neighbour: AgentId) -> Option<Claim<S>> {
        self.peers.claim(neighbour)
    }

    /// Every lock this agent has granted that is live at `now_us`: the attempt it backs and when
    /// its freeze lease runs out.
    pub fn freezes(&self, now_us: u64) -> impl Iterator<Item = (AttemptId, u64)> + '_ {
        self.peers.freezes(now_us)
    }

    /// Why an attempt could not start now, the live attempt aside.
    fn refusal(&self, now_us: u64) -> Option<BeginError> {
        if !self.may_change_setpoint(now_us) {
            return Some(BeginError::Frozen);
        }
        self.yielding
            .filter(|y| now_us < y.until)
            .map(|y| BeginError::Yielding { to: y.holder.agent })
    }

    /// A new request: grant it, or deny it when this agent's own live attempt is older. Granting
    /// while mid-attempt first aborts the attempt (it is younger), so the roles never overlap and
    /// the older attempt never waits on a younger one.
    fn on_request(
        &mut self,
        now_us: u64,
        attempt: AttemptId,
        priority: Priority,
        current: S,
        proposed: S,
        out: &mut Vec<Output<S>>,
    ) {
        self.lamport = self.lamport.max(priority.stamp);
        if !self.peers.is_new(attempt) {
            return;
        }
        if let Some(own) = &self.attempt {
            if !priority.beats(own.priority) {
                self.peers.deny(attempt, current);
                let deny = LockMessage::Deny {
                    attempt,
                    holder: own.id,
                };
                out.push(Output::Send {
                    to: attempt.agent,
                    message: deny,
                });
                return;
            }
            self.conclude(
                Verdict::Abort(AbortReason::Preempted { by: attempt.agent }),
                out,
            );
        }
        let freeze_until = now_us.saturating_add(self.config.freeze_lease_us);
        self.peers.grant(attempt, current, proposed, freeze_until);
        let grant = LockMessage::Grant {
            attempt,
            setpoint: self.setpoint,
        };
        out.push(Output::Send {
            to: attempt.agent,
            message: grant,
        });
    }

    /// A grant counts only for the live attempt and only once per requested neighbour; a late one
    /// (the attempt already ended, and its outcome already sent to the granter) is ignored.
    fn on_grant(
        &mut self,
        from: AgentId,
        attempt: AttemptId,
        setpoint: S,
        out: &mut Vec<Output<S>>,
    ) {
        let Some(live) = self.attempt.as_mut().filter(|a| a.id == attempt) else {
            return;
        };
        if live.record_grant(from, setpoint) {
            self.peers.granted_by(from, setpoint);
            out.extend(live.check_if_complete());
        }
    }

    /// A denial of the live attempt by a neighbour still awaited aborts it, and the next attempt
    /// yields to the denier's unless that has been heard of already.
    fn on_deny(
        &mut self,
        now_us: u64,
        from: AgentId,
        attempt: AttemptId,
        holder: AttemptId,
        out: &mut Vec<Output<S>>,
    ) {
        if !self
            .attempt
            .as_ref()
            .is_some_and(|a| a.id == attempt && a.awaits(from))
        {
            return;
        }
        self.conclude(Verdict::Abort(AbortReason::Denied { by: from }), out);
        if holder.agent == from && !self.peers.has_heard(holder) {
            let until = now_us.saturating_add(self.config.grant_validity_us);
            self.yielding = Some(Yield { holder, until });
        }
    }

    /// Expiries due by `now_us`; only the attempt's produces outputs.
    fn expire(&mut self, now_us: u64) -> Vec<Output<S>> {
        let mut out = Vec::new();
        if self
            .attempt
            .as_ref()
            .is_some_and(|a| now_us >= a.valid_until)
        {
            self.conclude(Verdict::Abort(AbortReason::Timeout), &mut out);
        }
        self.peers.expire(now_us);
        if self.yielding.is_some_and(|y| now_us >= y.until) {
            self.yielding = None;
        }
        out
    }

    /// Ends the live attempt: moves on a commit, tells every requested neighbour (the release)
    /// but a denier (it holds no lock for the attempt and knows the requester has not moved),
    /// reports the end to the driver. The pending update's priority is dropped once Algorithm 1
    /// has decided it; any other end keeps it for the retry.
    fn conclude(&mut self, verdict: Verdict, out: &mut Vec<Output<S>>) {
        let Some(attempt) = self.attempt.take() else {
            return;
        };
        let committed = verdict == Verdict::Commit;
        if committed {
            self.setpoint = attempt.proposed;
        }
        if committed || verdict == Verdict::Abort(AbortReason::Blocked) {
            self.pending = None;
        }
        let outcome = LockMessage::Outcome {
            attempt: attempt.id,
            committed,
            setpoint: self.setpoint,
        };
        let denier = match verdict {
            Verdict::Abort(AbortReason::Denied { by }) => Some(by),
            _ => None,
        };
        let released = attempt.neighbours().filter(|&n| Some(n) != denier);
        out.extend(released.map(|to| Output::Send {
            to,
            message: outcome,
        }));
        out.push(match verdict {
            Verdict::Commit => Output::Committed {
                attempt: attempt.id,
                setpoint: self.setpoint,
            },
            Verdict::Abort(reason) => Output::Aborted {
                attempt: attempt.id,
                reason,
            },
        });
    }
}
