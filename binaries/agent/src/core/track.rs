//! Flight: the safe-tracking step, checked by Algorithm 1 under the neighbour lock.

use std::collections::BTreeMap;

use nalgebra::Vector2;
use swarmbridge_lock::{AbortReason, Output, may_bypass};
use swarmbridge_protocol::lock::{AgentId, Setpoint};
use swarmbridge_protocol::swarm::{PeerBody, Wake};
use swarmbridge_safety::{Claim, Decision, decide, tracking};

use super::{ArenaAgent, Outbox, Shared, arr, vec2};

#[derive(Debug)]
pub(super) struct PendingTrack {
    pub(super) seq: u32,
    pub(super) proposed: Vector2<f64>,
    /// Lost neighbours the attempt goes on without: checked at their claims, as fixed obstacles.
    pub(super) bypassed: Vec<AgentId>,
}

impl ArenaAgent {
    pub(super) fn on_track(&mut self, shared: &Shared, now_us: u64, seq: u32, out: &mut Outbox) {
        let action = self.last_action.index() as u8;
        let Some(proposed) =
            tracking::propose(&shared.sets, &self.state, self.setpoint, self.target_point)
        else {
            out.world
                .push(self.reply(seq, self.tracking_wake(), action, false));
            return;
        };
        if !shared.task.filter.enabled {
            self.setpoint = proposed;
            out.world
                .push(self.reply(seq, Wake::InnerSet, action, false));
            return;
        }
        let lost = |n: AgentId| self.lost & (1 << n) != 0;
        let hood = self
            .lock
            .neighbourhood(self.neighbour_ids(), lost, may_bypass);
        let Ok(hood) = hood else {
            // Fail-safe: no commit without the grant of a lost neighbour this agent may not
            // bypass. Wait for the neighbourhood to change.
            out.world
                .push(self.reply(seq, Wake::NeighbourChange, action, false));
            return;
        };
        match self.lock.begin(now_us, arr(proposed), hood.requested) {
            Ok(outputs) => {
                self.track = Some(PendingTrack {
                    seq,
                    proposed,
                    bypassed: hood.bypassed,
                });
                self.carry_out(shared, now_us, outputs, out);
            }
            // Frozen by a grant, or yielding to an older attempt: try again at the next step.
            Err(_) => out
                .world
                .push(self.reply(seq, Wake::InnerSet, action, false)),
        }
    }

    pub(super) fn carry_out(
        &mut self,
        shared: &Shared,
        now_us: u64,
        outputs: Vec<Output>,
        out: &mut Outbox,
    ) {
        let mut queue = std::collections::VecDeque::from(outputs);
        while let Some(output) = queue.pop_front() {
            match output {
                Output::Send { to, message } => {
                    out.peer(to, self.arena, self.episode, PeerBody::Lock(message));
                }
                Output::Check { grants, .. } => {
                    let commit = self.check(shared, &grants);
                    queue.extend(self.lock.resolve(now_us, commit));
                }
                Output::Committed { setpoint, .. } => {
                    self.setpoint = vec2(setpoint);
                    self.finish_track(Wake::InnerSet, false, out);
                }
                Output::Aborted { reason, .. } => {
                    let blocked = reason == AbortReason::Blocked;
                    let wake = if blocked {
                        Wake::NeighbourChange
                    } else {
                        Wake::InnerSet
                    };
                    self.finish_track(wake, blocked, out);
                }
            }
        }
    }

    /// Algorithm 1 on the frozen grants, with every pending setpoint this agent knows of, and on
    /// the claims of the lost neighbours it bypasses; each neighbour also where the world flies
    /// its UAV, if that is elsewhere (a commit of its that has not reached the world). Records
    /// every neighbour that blocked.
    fn check(&mut self, shared: &Shared, grants: &[(AgentId, Setpoint)]) -> bool {
        let Some(track) = &self.track else {
            return false;
        };
        let known: BTreeMap<AgentId, Vector2<f64>> = self
            .lock
            .claims()
            .filter_map(|(id, c)| c.pending.map(|p| (id, vec2(p))))
            .collect();
        let mut claims: Vec<(AgentId, Claim)> = grants
            .iter()
            .map(|&(id, sp)| {
                (
                    id,
                    Claim {
                        setpoint: vec2(sp),
                        pending: known.get(&id).copied(),
                    },
                )
            })
            .collect();
        for &id in &track.bypassed {
            // The lock never forgets a claim, and it had this one when the attempt began.
            let Some(c) = self.lock.claim(id) else {
                return false;
            };
            let claim = Claim {
                setpoint: vec2(c.setpoint),
                pending: c.pending.map(vec2),
            };
            claims.push((id, claim));
        }
        let applied: Vec<(AgentId, Claim)> = claims
            .iter()
            .filter_map(|(id, claim)| {
                let at = vec2(self.applied_setpoint(*id)?);
                (!claim.setpoints().any(|sp| sp == at)).then(|| (*id, Claim::settled(at)))
            })
            .collect();
        claims.extend(applied);
        match decide(
            &shared.sets,
            track.proposed,
            claims.iter().map(|(id, c)| (*id, c)),
        ) {
            Decision::Commit => true,
            Decision::Blocked(by) => {
                for id in by {
                    self.blocked_by |= 1 << id;
                }
                self.triggered = true;
                false
            }
        }
    }

    fn finish_track(&mut self, wake: Wake, blocked: bool, out: &mut Outbox) {
        // An attempt that outlived its Track event (real time: a Decide came meanwhile) still
        // reports its setpoint: the world must fly the UAV where the neighbours were told it is.
        // A seq of 0 answers no event (event seqs start at 1), so only the setpoint is applied.
        let seq = self.track.take().map_or(0, |t| t.seq);
        out.world
            .push(self.reply(seq, wake, self.last_action.index() as u8, blocked));
    }
}
