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
//! Every key is owned by one [`Role`]: only that process may put on it (or hold the liveliness
//! token), and its certificate's common name is [`Role::name`]. [`Keys::owned_by`] lists what each
//! role owns, which is what the swarm's access control allows and nothing more; [`Keys::sender`]
//! tells a receiver which role a key names, so it can refuse a message whose payload names
//! another.
//!
//! Subscriptions: agent i listens on `sb/<run>/agent/<i>/world` and `sb/<run>/agent/<i>/peer/*`;
//! the world on `sb/<run>/world/**`; the learner on `sb/<run>/learner/**`, `sb/<run>/report` and
//! `sb/<run>/progress`;
//! every agent on `sb/<run>/weights`; the world on `sb/<run>/pace` and `sb/<run>/alive/learner`;
//! every process on `sb/<run>/control`.

use crate::lock::AgentId;

/// The processes of a swarm, as the keys name them: who may send what.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// `sb-world`.
    World,
    /// `sb-agent --id i`.
    Agent(AgentId),
    /// `sb-learner`.
    Learner,
    /// The `swarmbridge` launcher (the only sender of [`Control`](crate::swarm::Control)).
    Launcher,
}

impl Role {
    /// The identity of the role: the common name of its certificate, and the subject of the
    /// access-control rules that let it send.
    pub fn name(self) -> String {
        match self {
            Self::World => "world".to_owned(),
            Self::Agent(i) => format!("agent-{i}"),
            Self::Learner => "learner".to_owned(),
            Self::Launcher => "launcher".to_owned(),
        }
    }

    /// Every role of a swarm of `agents` agents.
    pub fn all(agents: usize) -> impl Iterator<Item = Self> {
        let agents = (0..agents).filter_map(|i| AgentId::try_from(i).ok().map(Self::Agent));
        [Self::World, Self::Learner, Self::Launcher]
            .into_iter()
            .chain(agents)
    }
}

/// What one role may send: the keys it puts on and the liveliness tokens it declares (key
/// expressions, with `*` where any agent or run fits).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Owned {
    /// Keys of its messages.
    pub puts: Vec<String>,
    /// Keys of its liveliness tokens.
    pub tokens: Vec<String>,
}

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

    /// The key expressions of every run at once (`sb/*/...`): what credentials made for a swarm
    /// allow, whatever its run name.
    pub fn every_run() -> Self {
        Self {
            prefix: "sb/*".to_owned(),
        }
    }

    /// Everything of this run (every run for [`Self::every_run`]).
    pub fn all(&self) -> String {
        format!("{}/**", self.prefix)
    }

    /// What `role` may send, as key expressions of this run.
    pub fn owned_by(&self, role: Role) -> Owned {
        let p = &self.prefix;
        match role {
            Role::World => Owned {
                puts: vec![format!("{p}/agent/*/world"), self.report(), self.progress()],
                tokens: vec![self.alive_world()],
            },
            Role::Agent(i) => Owned {
                puts: vec![
                    self.world_from_agent(i),
                    format!("{p}/agent/*/peer/{i}"),
                    self.learner_from_agent(i),
                ],
                tokens: vec![self.alive_agent(i)],
            },
            Role::Learner => Owned {
                puts: vec![self.weights(), self.pace()],
                tokens: vec![self.alive_learner()],
            },
            Role::Launcher => Owned {
                puts: vec![self.control()],
                tokens: Vec::new(),
            },
        }
    }

    /// The role a message on `key` must come from, if the key is one of this run's and names a
    /// sender: the agent a `.../world/agent/<i>`, `.../peer/<i>` or `.../learner/agent/<i>` key
    /// ends in, or the world, learner or launcher for their keys.
    pub fn sender(&self, key: &str) -> Option<Role> {
        let rest = key.strip_prefix(self.prefix.as_str())?.strip_prefix('/')?;
        let chunks: Vec<&str> = rest.split('/').collect();
        let agent = |chunk: &str| chunk.parse().ok().map(Role::Agent);
        match chunks.as_slice() {
            ["agent", _, "world"] | ["report"] | ["progress"] => Some(Role::World),
            ["world", "agent", i] | ["agent", _, "peer", i] | ["learner", "agent", i] => agent(i),
            ["weights"] | ["pace"] => Some(Role::Learner),
            ["control"] => Some(Role::Launcher),
            _ => None,
        }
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

    /// Every key of a role's own is named as sent by that role, and by no other; the patterns
    /// of every run cover this run's keys.
    #[test]
    fn each_key_names_the_one_role_that_owns_it() {
        let k = Keys::new("r1").unwrap();
        let sent: Vec<(String, Role)> = vec![
            (k.agent_from_world(2), Role::World),
            (k.report(), Role::World),
            (k.progress(), Role::World),
            (k.world_from_agent(4), Role::Agent(4)),
            (k.agent_from_peer(1, 4), Role::Agent(4)),
            (k.learner_from_agent(4), Role::Agent(4)),
            (k.weights(), Role::Learner),
            (k.pace(), Role::Learner),
            (k.control(), Role::Launcher),
        ];
        for (key, role) in &sent {
            assert_eq!(k.sender(key), Some(*role), "{key}");
            assert_eq!(Keys::new("r2").unwrap().sender(key), None, "another run's");
            let owners: Vec<Role> = Role::all(5)
                .filter(|&r| {
                    Keys::every_run()
                        .owned_by(r)
                        .puts
                        .iter()
                        .any(|pattern| matches(pattern, key))
                })
                .collect();
            assert_eq!(owners, [*role], "{key}");
        }
        assert_eq!(k.sender(&k.alive_agent(1)), None, "tokens are not messages");
        assert_eq!(k.sender("sb/r1/world/agent/x"), None);
    }

    /// Zenoh's own matching, the one its access control applies to these patterns.
    fn matches(pattern: &str, key: &str) -> bool {
        let pattern = zenoh::key_expr::keyexpr::new(pattern).unwrap();
        let key = zenoh::key_expr::keyexpr::new(key).unwrap();
        pattern.includes(key)
    }

    #[test]
    fn a_run_name_must_be_one_chunk() {
        for bad in ["", "a/b", "a*", "x$y", "q?", "h#"] {
            assert!(Keys::new(bad).is_err(), "{bad:?}");
        }
    }
}
