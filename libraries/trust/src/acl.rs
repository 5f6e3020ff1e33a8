//! Zenoh access control for a swarm: deny by default; each identity may put only on the keys its
//! role owns and declare only its own liveliness token ([`Keys::owned_by`], the protocol's one
//! table of who owns what); every member may subscribe and ask.
//!
//! Zenoh filters in the instance whose configuration carries the rules, on its links to others,
//! by the other end's certificate common name (which it sees with mutual TLS only). So every peer
//! of a peer swarm carries the whole block and refuses, at ingress, what a link's identity does
//! not own; a router refuses it for its clients, and a client takes what its router relays.

use serde_json::{Value, json};
use swarmbridge_protocol::keys::{Keys, Role};

use crate::identity::Identity;

/// Every message kind Zenoh's access control knows.
const ALL_MESSAGES: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

/// What a member may do with anything of the swarm, whoever owns it: listen and ask.
const READ_MESSAGES: [&str; 4] = [
    "declare_subscriber",
    "declare_liveliness_subscriber",
    "liveliness_query",
    "query",
];

/// Which instance the rules are for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// A peer of a peer swarm: it checks every other peer itself.
    Peer,
    /// A client of a router: the router has checked what it relays.
    Client,
    /// The router: it checks its clients.
    Router,
}

/// The `access_control` block of a swarm of `agents` agents, for an instance on `side`.
pub fn access_control(agents: usize, side: Side) -> Value {
    let keys = Keys::every_run();
    let everything = vec![keys.all()];
    let members: Vec<String> = Identity::all(agents)
        .into_iter()
        .map(Identity::name)
        .collect();
    let mut rules = vec![
        rule("send", "egress", &ALL_MESSAGES, &everything),
        rule("read", "ingress", &READ_MESSAGES, &everything),
    ];
    let mut subjects = vec![json!({ "id": "members", "cert_common_names": members })];
    let mut policies = vec![json!({ "rules": ["send", "read"], "subjects": ["members"] })];
    for role in Role::all(agents) {
        let name = role.name();
        let owned = keys.owned_by(role);
        let mut own_rules = vec![format!("puts-{name}")];
        rules.push(rule(&own_rules[0], "ingress", &["put"], &owned.puts));
        if !owned.tokens.is_empty() {
            own_rules.push(format!("tokens-{name}"));
            rules.push(rule(
                &own_rules[1],
                "ingress",
                &["liveliness_token"],
                &owned.tokens,
            ));
        }
        subjects.push(json!({ "id": name, "cert_common_names": [name] }));
        policies.push(json!({ "rules": own_rules, "subjects": [name] }));
    }
    if side == Side::Client {
        rules.push(rule("relayed", "ingress", &ALL_MESSAGES, &everything));
        let router = Identity::Router.name();
        subjects.push(json!({ "id": router, "cert_common_names": [router] }));
        policies.push(json!({ "rules": ["relayed"], "subjects": [router] }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

fn rule(id: &str, flow: &str, messages: &[&str], key_exprs: &[String]) -> Value {
    json!({
        "id": id,
        "permission": "allow",
        "flows": [flow],
        "messages": messages,
        "key_exprs": key_exprs,
    })
}
