//! Separate hosts, for real (DESIGN §9): every process in its own Linux network namespace with its
//! own address (a veth pair to a bridge; addresses from the benchmarking range 198.18.0.0/15, only
//! inside namespaces this test makes and removes), started by hand as on separate machines, with
//! credentials from `swarmbridge certs` and the world's result file (`sb-world --json`):
//!
//! - peers over mutual TLS (QUIC), found by gossip through the world;
//! - a stock Zenoh router (`zenohd`, from crates.io) with every process its client;
//! - a partition: one agent's link cut for longer than the transport lease, then restored;
//! - a partial partition: the world and one agent unable to reach each other, over and over,
//!   while that agent still hears its neighbours (the world holds its UAV where the agent's last
//!   commit may not have reached it).
//!
//! Every episode finishes with zero violations. Where namespaces cannot be made (not root, no
//! `ip`), each test says so and passes without running: it cannot speak for such a machine.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use swarmbridge_e2e::{Scratch, bin_dir, succeeded};

/// One network of this test: a bridge in a namespace of its own, and hosts wired to it.
struct Net {
    bridge: String,
    hosts: Vec<Host>,
    children: Vec<Child>,
}

struct Host {
    ns: String,
    veth: String,
    address: String,
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

impl Net {
    /// A bridge and `hosts` hosts at 198.18.<net>.10, .11, …; `Err` if namespaces cannot be made.
    fn new(hosts: usize) -> Result<Self, String> {
        static NETS: AtomicU32 = AtomicU32::new(0);
        let net = NETS.fetch_add(1, Ordering::Relaxed);
        // Interface names hold at most 15 bytes.
        let tag = format!("{:05}{net:02}", std::process::id() % 100_000);
        let mut this = Self {
            bridge: format!("sbb{tag}"),
            hosts: Vec::new(),
            children: Vec::new(),
        };
        ip(&["netns", "add", &this.bridge])?;
        ip(&["-n", &this.bridge, "link", "add", "br0", "type", "bridge"])?;
        ip(&["-n", &this.bridge, "link", "set", "br0", "up"])?;
        for k in 0..hosts {
            let host = Host {
                ns: format!("sbh{tag}{k:02}"),
                veth: format!("sv{tag}{k:02}"),
                address: format!("198.18.{net}.{}", 10 + k),
            };
            let far = format!("sw{tag}{k:02}");
            ip(&["netns", "add", &host.ns])?;
            ip(&[
                "link", "add", &host.veth, "type", "veth", "peer", "name", &far,
            ])?;
            ip(&["link", "set", &host.veth, "netns", &host.ns])?;
            ip(&["link", "set", &far, "netns", &this.bridge])?;
            ip(&["-n", &this.bridge, "link", "set", &far, "master", "br0"])?;
            ip(&["-n", &this.bridge, "link", "set", &far, "up"])?;
            let cidr = format!("{}/24", host.address);
            ip(&["-n", &host.ns, "addr", "add", &cidr, "dev", &host.veth])?;
            ip(&["-n", &host.ns, "link", "set", &host.veth, "up"])?;
            ip(&["-n", &host.ns, "link", "set", "lo", "up"])?;
            this.hosts.push(host);
        }
        Ok(this)
    }

    /// Starts `program` on host `k`, its output to `log`.
    fn spawn(&mut self, k: usize, program: &Path, args: &[String], log: &Path) {
        let file = std::fs::File::create(log).unwrap();
        let child = Command::new("ip")
            .args(["netns", "exec", &self.hosts[k].ns])
            .arg(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(file.try_clone().unwrap())
            .stderr(file)
            .spawn()
            .unwrap();
        self.children.push(child);
    }

    /// Takes host `k`'s link down (`up = false`) or up again.
    fn link(&self, k: usize, up: bool) {
        let host = &self.hosts[k];
        let state = if up { "up" } else { "down" };
        ip(&["-n", &host.ns, "link", "set", &host.veth, state]).unwrap();
    }
}

impl Net {
    /// Makes hosts `a` and `b` unable to reach each other (`cut`) or able again, every other
    /// link untouched: a route that drops what each sends to the other.
    fn cut_between(&self, a: usize, b: usize, cut: bool) {
        let verb = if cut { "add" } else { "del" };
        for (from, to) in [(a, b), (b, a)] {
            let to = format!("{}/32", self.hosts[to].address);
            ip(&["-n", &self.hosts[from].ns, "route", verb, "blackhole", &to]).unwrap();
        }
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        for child in &mut self.children {
            let _ = child.kill();
            let _ = child.wait();
        }
        for host in &self.hosts {
            let _ = ip(&["netns", "del", &host.ns]);
        }
        let _ = ip(&["netns", "del", &self.bridge]);
    }
}

/// The network, or why this machine cannot make one (the test then passes without running).
fn net(hosts: usize) -> Option<Net> {
    match Net::new(hosts) {
        Ok(net) => Some(net),
        Err(why) => {
            eprintln!("skipped: cannot make network namespaces here ({why}); run as root");
            None
        }
    }
}

const EPISODES: usize = 6;

fn experiment(scratch: &Scratch, episodes: usize) -> PathBuf {
    experiment_with(scratch, "slot", episodes, 2, "")
}

/// The hosts' experiment flying `policy` in `arenas` arenas, with the lines `run` added to its
/// `[run]` table.
fn experiment_with(
    scratch: &Scratch,
    policy: &str,
    episodes: usize,
    arenas: usize,
    run: &str,
) -> PathBuf {
    scratch.experiment(
        "hosts",
        &format!(
            "name = \"hosts\"\npolicy = \"{policy}\"\n[run]\narenas = {arenas}\nepisodes = {episodes}\n\
             {run}[task]\nagents = 3\n"
        ),
    )
}

/// `swarmbridge certs` for 3 agents.
fn certs(scratch: &Scratch, args: &[&str]) -> PathBuf {
    let dir = scratch.0.join("certs");
    succeeded(
        Command::new(bin_dir().join("swarmbridge"))
            .args(["certs", "--out"])
            .arg(&dir)
            .args(["--agents", "3"])
            .args(args),
    );
    dir
}

fn args(items: &[&str], config: &Path) -> Vec<String> {
    let mut v: Vec<String> = items.iter().map(|s| (*s).to_owned()).collect();
    v.extend(["--zenoh-config".to_owned(), config.display().to_string()]);
    v
}

/// Starts the world on host `world` and agent i on host `first_agent + i`, on `experiment`.
fn start_swarm(
    net: &mut Net,
    scratch: &Scratch,
    certs: &Path,
    (world, first_agent): (usize, usize),
    experiment: &Path,
) {
    let experiment = experiment.display().to_string();
    let result = scratch.0.join("result.json").display().to_string();
    let bins = bin_dir();
    let common = ["--run", "hosts", "--experiment", &experiment];
    let mut world_args = args(&common, &certs.join("world.json5"));
    world_args.extend(["--json".to_owned(), result]);
    net.spawn(
        world,
        &bins.join("sb-world"),
        &world_args,
        &scratch.0.join("world.log"),
    );
    for i in 0..3 {
        let mut agent = args(&common, &certs.join(format!("agent-{i}.json5")));
        agent.extend(["--id".to_owned(), i.to_string()]);
        let log = scratch.0.join(format!("agent{i}.log"));
        net.spawn(first_agent + i, &bins.join("sb-agent"), &agent, &log);
    }
}

/// Waits for the world's result file; panics with the logs after `limit`.
fn result(scratch: &Scratch, limit: Duration) -> serde_json::Value {
    let path = scratch.0.join("result.json");
    let deadline = Instant::now() + limit;
    while Instant::now() < deadline {
        if let Ok(text) = std::fs::read_to_string(&path)
            && let Ok(value) = serde_json::from_str(&text)
        {
            return value;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let log = |name: &str| std::fs::read_to_string(scratch.0.join(name)).unwrap_or_default();
    panic!(
        "no result within {limit:?}\nworld:\n{}\nagent0:\n{}",
        log("world.log"),
        log("agent0.log")
    );
}

/// Waits until `process`'s log contains `line`; panics with the log after two minutes.
fn wait_for_log(scratch: &Scratch, process: &str, line: &str) {
    let deadline = Instant::now() + Duration::from_secs(120);
    while !scratch.log_file(process).contains(line) {
        assert!(
            Instant::now() < deadline,
            "{process} never logged {line:?}:\n{}",
            scratch.log_file(process)
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn assert_safe_and_complete(result: &serde_json::Value, episodes: usize) {
    assert_eq!(result["episodes"], episodes, "{result}");
    assert_eq!(result["safety_violations"], 0, "{result}");
    assert_eq!(result["collisions"], 0, "{result}");
}

#[test]
fn peers_on_separate_hosts_over_mutual_tls() {
    let Some(mut net) = net(4) else { return };
    let scratch = Scratch::new("hosts-peers");
    let endpoint = format!("quic/{}:7447", net.hosts[0].address);
    let certs = certs(&scratch, &["--endpoint", &endpoint]);
    start_swarm(
        &mut net,
        &scratch,
        &certs,
        (0, 1),
        &experiment(&scratch, EPISODES),
    );
    assert_safe_and_complete(&result(&scratch, Duration::from_secs(240)), EPISODES);
}

#[test]
fn clients_of_a_stock_router_on_separate_hosts() {
    // The test command installs a stock zenohd and names it (unless SWARMBRIDGE_WITH_ZENOHD=0).
    let Some(zenohd) = std::env::var_os("SWARMBRIDGE_ZENOHD")
        .map(PathBuf::from)
        .filter(|p| p.is_file())
    else {
        eprintln!("skipped: SWARMBRIDGE_ZENOHD names no zenohd (scripts/test.sh installs one)");
        return;
    };
    let Some(mut net) = net(5) else { return };
    let scratch = Scratch::new("hosts-router");
    let endpoint = format!("quic/{}:7447", net.hosts[0].address);
    let certs = certs(&scratch, &["--topology", "router", "--endpoint", &endpoint]);
    let router = vec![
        "-c".to_owned(),
        certs.join("router.json5").display().to_string(),
    ];
    net.spawn(0, &zenohd, &router, &scratch.0.join("router.log"));
    start_swarm(
        &mut net,
        &scratch,
        &certs,
        (1, 2),
        &experiment(&scratch, EPISODES),
    );
    assert_safe_and_complete(&result(&scratch, Duration::from_secs(240)), EPISODES);
}

#[test]
fn an_agent_cut_off_beyond_its_lease_holds_and_rejoins() {
    let Some(mut net) = net(4) else { return };
    let scratch = Scratch::new("hosts-partition");
    let endpoint = format!("quic/{}:7447", net.hosts[0].address);
    let certs = certs(&scratch, &["--endpoint", &endpoint, "--lease-ms", "1000"]);
    // Paced by the wall clock, so that on a machine of any speed the run outlasts the cut, the
    // lease and Zenoh's reconnection, which retries a lost endpoint up to 4 s apart: in
    // lockstep a fast machine flies the rest of the run before the agent is back.
    let episodes = 2;
    let experiment = experiment_with(
        &scratch,
        "slot",
        episodes,
        2,
        &format!("clock = \"realtime\"\nrealtime_speed = {PARTITION_SPEED}\n"),
    );
    start_swarm(&mut net, &scratch, &certs, (0, 1), &experiment);
    // The world has seen every agent and started its episodes.
    wait_for_log(&scratch, "world", "starting");
    std::thread::sleep(Duration::from_secs(2));
    // Agent 1 (host 2) off the network until the world has released it, and a lease more.
    net.link(2, false);
    wait_for_log(&scratch, "world", "releasing it agent=1");
    std::thread::sleep(Duration::from_secs(1));
    net.link(2, true);
    let result = result(&scratch, Duration::from_secs(360));
    assert_safe_and_complete(&result, episodes);
    let world = scratch.log_file("world");
    let agent = scratch.log_file("agent1");
    assert!(
        world.contains("releasing it agent=1"),
        "the world released the cut agent (its UAV holds):\n{world}"
    );
    assert!(
        world.contains("agent back (liveliness) agent=1")
            || world.contains("heard from again agent=1"),
        "the agent rejoined:\n{world}"
    );
    assert!(agent.contains("the world is back"), "{agent}");
}

#[test]
fn a_world_and_an_agent_cut_from_each_other_alone_stay_safe() {
    let Some(mut net) = net(4) else { return };
    let scratch = Scratch::new("hosts-partial");
    let endpoint = format!("quic/{}:7447", net.hosts[0].address);
    let certs = certs(&scratch, &["--endpoint", &endpoint, "--lease-ms", "1000"]);
    // Many arenas, so that commits are under way whenever a cut begins.
    let episodes = 128;
    let experiment = experiment_with(&scratch, PARTIAL_POLICY, episodes, 64, "");
    start_swarm(&mut net, &scratch, &certs, (0, 1), &experiment);
    // The world has seen every agent and started its episodes.
    wait_for_log(&scratch, "world", "starting");
    // The world (host 0) and agent 1 (host 2) apart for two leases, then together, over and
    // over; agent 1 and its neighbours hear each other throughout.
    for _ in 0..PARTIAL_CUTS {
        net.cut_between(0, 2, true);
        std::thread::sleep(Duration::from_secs(2));
        net.cut_between(0, 2, false);
        std::thread::sleep(Duration::from_secs(2));
    }
    let result = result(&scratch, Duration::from_secs(600));
    let world = scratch.log_file("world");
    assert!(
        world.contains("releasing it agent=1"),
        "the world released the agent cut from it:\n{world}"
    );
    assert!(
        scratch.log_file("agent1").contains("the world is back"),
        "{}",
        scratch.log_file("agent1")
    );
    assert_safe_and_complete(&result, episodes);
}

/// Simulated seconds per wall-clock second in the partition test: an episode's 100 decision steps
/// of 6 s take 30 s.
const PARTITION_SPEED: f64 = 20.0;

/// The policy of the partial-partition test.
const PARTIAL_POLICY: &str = "random";
/// How many times the partial-partition test cuts the world from an agent.
const PARTIAL_CUTS: usize = 8;
