//! A stop signal is latched for the whole process: a SIGTERM that arrives while no swarm is
//! running (between a training and its evaluation) still stops the next swarm. Its own test
//! binary, because it signals its own process.

use std::time::Duration;

use swarmbridge_launch::swarm::{StopSignal, stop_signals};

#[test]
fn a_signal_between_two_swarms_reaches_the_second() {
    // The first swarm's receiver, dropped before the signal: the handlers stay installed.
    drop(stop_signals().expect("listening"));
    let status = std::process::Command::new("kill")
        .args(["-TERM", &std::process::id().to_string()])
        .status()
        .expect("running kill");
    assert!(status.success());
    // The next swarm takes its receiver only after the signal.
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    let seen = loop {
        let seen = *stop_signals().expect("listening").borrow();
        if seen.is_some() || std::time::Instant::now() > deadline {
            break seen;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(seen, Some(StopSignal::Terminate));
    // Still alive: the handler replaced the default action, and a second signal changes nothing.
    let status = std::process::Command::new("kill")
        .args(["-INT", &std::process::id().to_string()])
        .status()
        .expect("running kill");
    assert!(status.success());
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(
        *stop_signals().expect("listening").borrow(),
        Some(StopSignal::Terminate)
    );
}
