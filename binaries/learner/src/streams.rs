//! Which agents' transition streams have gone quiet while the others' have not.
//!
//! In a lockstep training every agent acts in every arena at every decision step, so while any
//! agent's transitions arrive, all should. One agent that stays quiet while the others send has
//! lost its link to the learner though its links to the world and its neighbours still work (a
//! Zenoh session can split that way: eclipse-zenoh/zenoh#2806). Its running count of transitions
//! sent cannot tell the learner, since no batch of it arrives; only the silence can.

use std::time::{Duration, Instant};

/// When each agent's transitions last arrived.
#[derive(Debug, Clone)]
pub struct Streams {
    /// Since when the learner listens: an agent never heard is quiet since then.
    start: Instant,
    last: Vec<Option<Instant>>,
}

impl Streams {
    /// Streams of agents `0..agents`, listened to from `now`.
    pub fn new(agents: usize, now: Instant) -> Self {
        Self {
            start: now,
            last: vec![None; agents],
        }
    }

    /// How many agents' streams are watched.
    pub fn agents(&self) -> usize {
        self.last.len()
    }

    /// Transitions of `agent` arrived at `now` (agents out of range are ignored).
    pub fn heard(&mut self, agent: usize, now: Instant) {
        if let Some(last) = self.last.get_mut(agent) {
            *last = Some(now);
        }
    }

    /// The agents quiet for at least `quiet` at `now`, with how long, while another agent was
    /// heard within `fresh`. Empty when nobody was heard that recently: a world held by the
    /// learner's pace or between sessions silences every agent alike.
    pub fn quiet(&self, now: Instant, quiet: Duration, fresh: Duration) -> Vec<(usize, Duration)> {
        let since =
            |last: &Option<Instant>| now.saturating_duration_since(last.unwrap_or(self.start));
        if !self.last.iter().any(|l| l.is_some() && since(l) <= fresh) {
            return Vec::new();
        }
        self.last
            .iter()
            .enumerate()
            .map(|(agent, last)| (agent, since(last)))
            .filter(|&(_, d)| d >= quiet)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const QUIET: Duration = Duration::from_secs(10);
    const FRESH: Duration = Duration::from_secs(2);

    fn secs(s: u64) -> Duration {
        Duration::from_secs(s)
    }

    #[test]
    fn an_agent_quiet_while_the_others_send_is_named() {
        let t0 = Instant::now();
        let mut s = Streams::new(3, t0);
        for a in 0..3 {
            s.heard(a, t0 + secs(1));
        }
        s.heard(0, t0 + secs(20));
        s.heard(2, t0 + secs(20));
        assert_eq!(s.quiet(t0 + secs(21), QUIET, FRESH), vec![(1, secs(20))]);
        assert_eq!(
            s.quiet(t0 + secs(5), QUIET, FRESH),
            vec![],
            "not quiet long enough"
        );
    }

    #[test]
    fn an_agent_never_heard_is_quiet_since_the_start() {
        let t0 = Instant::now();
        let mut s = Streams::new(2, t0);
        s.heard(0, t0 + secs(30));
        assert_eq!(s.quiet(t0 + secs(31), QUIET, FRESH), vec![(1, secs(31))]);
    }

    #[test]
    fn everyone_quiet_alike_is_no_one_quiet() {
        let t0 = Instant::now();
        let mut s = Streams::new(3, t0);
        for a in 0..3 {
            s.heard(a, t0 + secs(1));
        }
        assert_eq!(s.quiet(t0 + secs(60), QUIET, FRESH), vec![], "a held world");
        assert_eq!(
            Streams::new(3, t0).quiet(t0 + secs(60), QUIET, FRESH),
            vec![]
        );
    }

    #[test]
    fn agents_out_of_range_are_ignored() {
        let t0 = Instant::now();
        let mut s = Streams::new(1, t0);
        s.heard(5, t0 + secs(1));
        assert_eq!(s.quiet(t0 + secs(20), QUIET, FRESH), vec![]);
    }
}
