//! Which agents the world still waits for, as plain bookkeeping handed the time.
//!
//! In lockstep the world waits for every reply it asked for, so an agent that stops answering
//! (crashed, frozen, cut off) would stop the arenas. It is given `reply_timeout` from its last
//! sign of life; then it is *silent*: released from every arena (its UAV keeps its setpoint)
//! until it is heard from again. Liveliness reporting it gone makes it silent at once.
//! A world whose every agent is silent has nobody to fly for: it notes since when
//! ([`Liveness::all_silent_since`]) so that it can hold its arenas and give up in time.
//! Times are microseconds of the caller's monotonic clock.

/// The world's view of every agent's liveness.
#[derive(Debug, Clone)]
pub struct Liveness {
    timeout_us: u64,
    /// While the world waits on an agent: since when it has heard nothing from it.
    awaiting_since: Vec<Option<u64>>,
    silent: Vec<bool>,
    /// Since when every agent has been silent, while all are.
    all_silent_since: Option<u64>,
}

impl Liveness {
    /// `agents` agents, each given `timeout_us` to answer.
    pub fn new(agents: usize, timeout_us: u64) -> Self {
        Self {
            timeout_us,
            awaiting_since: vec![None; agents],
            silent: vec![false; agents],
            all_silent_since: None,
        }
    }

    /// Events went to `agent` at `now_us`: if it owed nothing, its clock starts now.
    pub fn asked(&mut self, agent: usize, now_us: u64) {
        if let Some(since) = self.awaiting_since.get_mut(agent) {
            since.get_or_insert(now_us);
        }
    }

    /// A reply came from `agent` at `now_us`; `still_owes`: it owes a reply in some arena still.
    /// Any reply is a sign of life, so the clock restarts from it rather than running from the
    /// oldest event it owes (with many arenas it may always owe one). True if the agent was
    /// silent until now: the caller sends it events again.
    pub fn heard(&mut self, agent: usize, now_us: u64, still_owes: bool) -> bool {
        let Some(since) = self.awaiting_since.get_mut(agent) else {
            return false;
        };
        *since = still_owes.then_some(now_us);
        self.all_silent_since = None;
        std::mem::replace(&mut self.silent[agent], false)
    }

    /// Liveliness says `agent` is present again: true if it was silent (the caller sends it
    /// events again; what it owed was released with it).
    pub fn back(&mut self, agent: usize) -> bool {
        let was = self
            .silent
            .get_mut(agent)
            .is_some_and(|silent| std::mem::replace(silent, false));
        if was {
            self.all_silent_since = None;
        }
        was
    }

    /// `agent` is gone (liveliness) or has been released at `now_us`: not waited for, silent.
    pub fn lost(&mut self, agent: usize, now_us: u64) {
        if let Some(since) = self.awaiting_since.get_mut(agent) {
            *since = None;
            self.silent[agent] = true;
            if self.silent.iter().all(|&s| s) {
                self.all_silent_since.get_or_insert(now_us);
            }
        }
    }

    /// Since when every agent has been silent, if all are.
    pub fn all_silent_since(&self) -> Option<u64> {
        self.all_silent_since
    }

    /// When the next awaited agent's time runs out, if any is awaited.
    pub fn next_deadline(&self) -> Option<u64> {
        self.awaiting_since
            .iter()
            .flatten()
            .min()
            .map(|since| since.saturating_add(self.timeout_us))
    }

    /// The awaited agents whose time has run out by `now_us`, now silent (the caller releases
    /// them).
    pub fn expire(&mut self, now_us: u64) -> Vec<usize> {
        let expired: Vec<usize> = (0..self.awaiting_since.len())
            .filter(|&i| {
                self.awaiting_since[i]
                    .is_some_and(|since| now_us.saturating_sub(since) >= self.timeout_us)
            })
            .collect();
        for &i in &expired {
            self.lost(i, now_us);
        }
        expired
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_agent_that_stops_answering_is_released_after_the_timeout_and_taken_back_when_heard() {
        let mut l = Liveness::new(2, 1_000);
        assert_eq!(l.next_deadline(), None, "nobody is waited for");
        l.asked(0, 100);
        l.asked(1, 100);
        l.asked(0, 600);
        assert_eq!(
            l.next_deadline(),
            Some(1_100),
            "the clock runs from the first ask"
        );
        assert!(!l.heard(1, 900, true), "agent 1 was never silent");
        assert_eq!(l.expire(1_099), Vec::<usize>::new());
        assert_eq!(l.expire(1_100), [0], "agent 0 owes since 100");
        assert_eq!(
            l.next_deadline(),
            Some(1_900),
            "agent 1's clock restarted at its reply"
        );
        assert!(l.heard(0, 1_200, false), "agent 0 is back");
        assert!(!l.heard(0, 1_300, false));
        assert_eq!(l.expire(10_000), [1]);
        assert_eq!(l.next_deadline(), None);
    }

    #[test]
    fn an_agent_liveliness_reports_gone_is_not_waited_for() {
        let mut l = Liveness::new(1, 1_000);
        l.asked(0, 0);
        l.lost(0, 0);
        assert_eq!(l.next_deadline(), None);
        assert!(l.expire(5_000).is_empty());
        assert!(l.back(0), "back by liveliness");
        assert!(!l.back(0), "once");
        l.lost(0, 5_000);
        assert!(l.heard(0, 6_000, true), "heard from again");
        assert_eq!(l.next_deadline(), Some(7_000));
        // Out-of-range ids (a key naming no agent) change nothing.
        l.asked(9, 0);
        l.lost(9, 0);
        assert!(!l.heard(9, 0, true));
    }

    #[test]
    fn every_agent_silent_is_noted_from_the_last_one_and_ends_with_any_sign_of_life() {
        let mut l = Liveness::new(3, 1_000);
        l.lost(0, 10);
        l.lost(1, 20);
        assert_eq!(l.all_silent_since(), None, "agent 2 is still there");
        l.asked(2, 30);
        assert_eq!(l.expire(1_030), [2]);
        assert_eq!(
            l.all_silent_since(),
            Some(1_030),
            "since the last went silent"
        );
        l.lost(0, 2_000);
        assert_eq!(
            l.all_silent_since(),
            Some(1_030),
            "a second loss starts nothing"
        );
        assert!(l.back(1));
        assert_eq!(l.all_silent_since(), None, "back by liveliness");
        l.lost(1, 3_000);
        assert_eq!(l.all_silent_since(), Some(3_000));
        assert!(l.heard(2, 3_500, false));
        assert_eq!(l.all_silent_since(), None, "a reply");
        // The control: silence of some is not silence of all.
        l.lost(1, 4_000);
        assert_eq!(l.all_silent_since(), None);
    }
}
