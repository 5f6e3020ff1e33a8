//! When the learner tells the world how far it may run ([`Pace`](swarmbridge_protocol::learning::Pace)).

/// Paces are sent whenever the allowance grows, and repeated unchanged now and then: a pace lost
/// under congestion would otherwise hold a world whose learner waits for its data. Times are
/// microseconds of the caller's monotonic clock.
#[derive(Debug, Clone)]
pub struct Pacer {
    repeat_us: u64,
    paced_to: u64,
    last_sent_us: Option<u64>,
}

impl Pacer {
    /// A pacer that repeats an unchanged pace every `repeat_us`.
    pub fn new(repeat_us: u64) -> Self {
        Self {
            repeat_us,
            paced_to: 0,
            last_sent_us: None,
        }
    }

    /// The pace to send at `now_us` for `allowance` (this session's environment steps the world
    /// may reach; `None`: it never waits), if one is due. A pace never goes back.
    pub fn due(&mut self, allowance: Option<u64>, now_us: u64) -> Option<u64> {
        let allowance = allowance?;
        let repeat = self
            .last_sent_us
            .is_none_or(|sent| now_us.saturating_sub(sent) >= self.repeat_us);
        if allowance <= self.paced_to && !repeat {
            return None;
        }
        self.paced_to = self.paced_to.max(allowance);
        self.last_sent_us = Some(now_us);
        Some(self.paced_to)
    }

    /// The furthest pace sent.
    pub fn paced_to(&self) -> u64 {
        self.paced_to
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pace_is_sent_when_it_grows_and_repeated_when_it_does_not() {
        let mut p = Pacer::new(500);
        assert_eq!(p.due(None, 0), None, "an unpaced world is never told");
        assert_eq!(p.due(Some(100), 0), Some(100));
        assert_eq!(p.due(Some(100), 499), None);
        assert_eq!(p.due(Some(150), 499), Some(150), "it grew");
        assert_eq!(p.due(Some(120), 998), None, "it never goes back");
        assert_eq!(p.due(Some(120), 999), Some(150), "repeated after 500 µs");
        assert_eq!(p.paced_to(), 150);
    }
}
