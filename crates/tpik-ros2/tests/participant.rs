//! A participant that goes leaves nothing running: its spinner's thread ends (a test binary
//! of its own, so no other test's participants share the process).

use std::time::{Duration, Instant};

use tpik_ros2::node::Participant;

/// The process's threads named as the spinner's (Linux: /proc/self/task/*/comm).
fn spinners() -> usize {
    std::fs::read_dir("/proc/self/task")
        .unwrap()
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("comm")).ok())
        .filter(|name| name.trim() == "ros2-spinner")
        .count()
}

#[test]
fn a_dropped_participant_stops_its_spinner() {
    assert_eq!(spinners(), 0);
    let p = Participant::join(
        233 - 1 - (std::process::id() % 8) as u16,
        "/",
        "short_lived",
    )
    .unwrap();
    let start = Instant::now();
    while spinners() == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no spinner thread"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    drop(p);
    let start = Instant::now();
    while spinners() > 0 {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the spinner outlived its participant"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}
