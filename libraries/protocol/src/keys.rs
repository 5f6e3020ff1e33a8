//! The key-expression scheme, in one place.
//!
//! Every key starts with `sb/<run>/`, where `<run>` names one swarm (one launcher invocation), so
//! several swarms can share a Zenoh network without hearing each other. Keys name their sender,
//! so a receiver that drops a bad message can log who sent it.
//!
//! | key | message | from → to |
//! |---|---|---|
//! | `sb/<run>/agent/<i>/world` | [`WorldToAgent`](crate::swarm::WorldToAgent) | world → agent i |
//! | `sb/<run>/world/agent/<i>` | [`AgentToWorld`](crate::swarm::AgentToWorld) | agent i → world |
//! | `sb/<run>/agent/<j>/peer/<i>` | [`PeerBatch`](crate::swarm::PeerBatch) | agent i → agent j |
//! | `sb/<run>/report` | [`Report`](crate::swarm::Report) | world → launcher and tools |
//! | `sb/<run>/control` | [`Control`](crate::swarm::Control) | launcher → everyone |
//! | `sb/<run>/learner/agent/<i>` | [`TransitionBatch`](crate::learning::TransitionBatch) | agent i → learner |
//! | `sb/<run>/weights` | [`Weights`](crate::learning::Weights) | learner → every agent |
//! | `sb/<run>/pace` | [`Pace`](crate::learning::Pace) | learner → world |
//! | `sb/<run>/progress` | [`Progress`](crate::learning::Progress) | world → learner |
//! | `sb/<run>/alive/world`, `sb/<run>/alive/agent/<i>`, `sb/<run>/alive/learner` | liveliness tokens | each process |
//!
//! Subscriptions: agent i listens on `sb/<run>/agent/<i>/world` and `sb/<run>/agent/<i>/peer/*`;
//! the world on `sb/<run>/world/**`; the learner on `sb/<run>/learner/**`, `sb/<run>/report` and
//! `sb/<run>/progress`;
//! every agent on `sb/<run>/weights`; the world on `sb/<run>/pace` and `sb/<run>/alive/learner`;
//! every process on `sb/<run>/control`.

use crate::lock::AgentId;

/// The keys of one run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    prefix: String,
}

impl Keys {
    /// The keys of run `run`. A run name is one key chunk: no `/`, `*`, `$`, `?` or `#`.
    pub fn new(run: &str) -> Result<Self, crate::Invalid> {
        if run.is_empty() || run.contains(['/', '*', '$', '?', '#']) {
            return Err(crate::Invalid::new(
                "run",
                format!("{run:?} is not a single key chunk"),
            ));
        }
        Ok(Self {
            prefix: format!("sb/{run}"),
        })
    }

    /// World → agent `i`.
    pub fn agent_from_world(&self, i: AgentId) -> String {
        format!("{}/agent/{i}/world", self.prefix)
    }
    /// Agent `from` → agent `to`.
    pub fn agent_from_peer(&self, to: AgentId, from: AgentId) -> String {
        format!("{}/agent/{to}/peer/{from}", self.prefix)
    }
    /// Every peer batch addressed to agent `i`.
    pub fn agent_peer_inbox(&self, i: AgentId) -> String {
        format!("{}/agent/{i}/peer/*", self.prefix)
    }
    /// Agent `i` → world.
    pub fn world_from_agent(&self, i: AgentId) -> String {
        format!("{}/world/agent/{i}", self.prefix)
    }
    /// Everything addressed to the world.
    pub fn world_inbox(&self) -> String {
        format!("{}/world/**", self.prefix)
    }
    /// Episode reports.
    pub fn report(&self) -> String {
        format!("{}/report", self.prefix)
    }
    /// Launcher control.
    pub fn control(&self) -> String {
        format!("{}/control", self.prefix)
    }
    /// The world's liveliness token.
    pub fn alive_world(&self) -> String {
        format!("{}/alive/world", self.prefix)
    }
    /// Agent `i`'s liveliness token.
    pub fn alive_agent(&self, i: AgentId) -> String {
        format!("{}/alive/agent/{i}", self.prefix)
    }
    /// Agent `i` → learner.
    pub fn learner_from_agent(&self, i: AgentId) -> String {
        format!("{}/learner/agent/{i}", self.prefix)
    }
    /// Everything addressed to the learner.
    pub fn learner_inbox(&self) -> String {
        format!("{}/learner/**", self.prefix)
    }
    /// Weights pushed by the learner.
    pub fn weights(&self) -> String {
        format!("{}/weights", self.prefix)
    }
    /// How far the learner lets the world run ahead.
    pub fn pace(&self) -> String {
        format!("{}/pace", self.prefix)
    }
    /// How far a held world has run, for its learner.
    pub fn progress(&self) -> String {
        format!("{}/progress", self.prefix)
    }
    /// The learner's liveliness token.
    pub fn alive_learner(&self) -> String {
        format!("{}/alive/learner", self.prefix)
    }
    /// Every agent's liveliness token.
    pub fn alive_agents(&self) -> String {
        format!("{}/alive/agent/*", self.prefix)
    }

    /// The agent id at the end of a key such as `.../peer/<i>` or `.../alive/agent/<i>`.
    pub fn trailing_agent(key: &str) -> Option<AgentId> {
        key.rsplit('/').next()?.parse().ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_name_their_sender_and_fall_under_the_inboxes() {
        let k = Keys::new("r1").unwrap();
        assert_eq!(k.agent_from_peer(2, 5), "sb/r1/agent/2/peer/5");
        assert_eq!(Keys::trailing_agent(&k.agent_from_peer(2, 5)), Some(5));
        assert_eq!(Keys::trailing_agent(&k.alive_agent(7)), Some(7));
        assert!(
            k.agent_from_peer(2, 5)
                .starts_with(k.agent_peer_inbox(2).trim_end_matches('*'))
        );
        assert!(
            k.world_from_agent(3)
                .starts_with(k.world_inbox().trim_end_matches("**"))
        );
    }

    #[test]
    fn a_run_name_must_be_one_chunk() {
        for bad in ["", "a/b", "a*", "x$y", "q?", "h#"] {
            assert!(Keys::new(bad).is_err(), "{bad:?}");
        }
    }
}
