//! The loop over real loopback UDP sockets (ephemeral ports), in a thread: valid states are
//! answered with `y`; every kind of bad input is counted and answered with the zero command
//! flagged with its reason (a foreign sender is ignored), and the loop goes on; a robot that
//! restarts (a new session) is answered again without the loop restarting.
//!
//! Wall-clock time is never asserted on: the machine may be loaded. Waits are generous
//! bounds (seconds) on what must happen; durations are checked on the loop's own clock (the
//! commands' `time`) and only from below.

mod common;

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use common::{Harness, config, state};
use tpik_rt::ClientError;
use tpik_rt::protocol::{Object, Pose, Reason, STATE_MAX, State, state_flags};

const WAIT: Duration = Duration::from_secs(5);

fn ok_for(h: &mut Harness, s: &State) -> tpik_rt::Command {
    h.client.send(s).unwrap();
    let c = h.wait_for(WAIT, |c| c.answers == s.sequence && c.reason == Reason::Ok);
    assert!(c.y().iter().all(|v| v.is_finite()));
    c
}

#[test]
fn answers_states_with_y_and_zero_before_any() {
    let mut h = Harness::start(config(200.0));
    let first = h
        .client
        .recv(WAIT)
        .unwrap()
        .expect("commands before any state");
    assert_eq!(first.reason, Reason::NoState);
    assert_eq!((first.answers, first.received), (0, 0));
    assert!(first.y().iter().all(|v| *v == 0.0));
    assert_eq!(first.dof(), 13);

    let s = state(1);
    let c = h.client.exchange(&s, WAIT).unwrap();
    assert_eq!(c.reason, Reason::Ok, "{c:?}");
    assert_eq!((c.answers, c.received), (1, 1));
    assert!(c.fresh && c.coordinated);
    assert!(c.compute_ns > 0);
    assert_eq!(c.state_timestamp, s.timestamp);
    assert!(
        c.y().iter().any(|v| *v != 0.0),
        "the grasp needs motion: {c:?}"
    );
    // without a new state it is held, not fresh, until the timeout
    let held = h.wait_for(WAIT, |c| !c.fresh);
    assert!(held.reason == Reason::Ok || held.reason == Reason::Stale);
    if held.reason == Reason::Ok {
        assert_eq!(held.y(), c.y());
    }
    let f = h.finish();
    assert_eq!(f.summary.counters.accepted, 1);
    assert_eq!(f.summary.counters.steps, 1);
    assert_eq!(f.summary.counters.rejected(), 0);
}

/// Every defective message of the issue, one after the other in one run.
#[test]
fn bad_messages_are_counted_and_answered_with_the_safe_command() {
    let mut h = Harness::start(config(200.0));
    let mut seq = 1;
    let _ = ok_for(&mut h, &state(seq));

    let good = h.stamped(state(2)).to_bytes();
    let n = good.len();
    let edit = |off: usize, v: &[u8]| {
        let mut b = good.to_vec();
        b[off..off + v.len()].copy_from_slice(v);
        b
    };
    let mut long = good.to_vec();
    long.push(0);
    let mut six_joints = h.stamped(State::new(2, 0.0, &[0.0; 6], Pose::IDENTITY).unwrap());
    six_joints.object = state(2).object;
    let cases: Vec<(&str, Vec<u8>, Reason)> = vec![
        ("bad magic", edit(0, b"XXXX"), Reason::Malformed),
        ("a command", edit(0, b"TPKC"), Reason::Malformed),
        (
            "garbage",
            (0..n).map(|i| (i * 37 % 251) as u8).collect(),
            Reason::Malformed,
        ),
        ("one byte too long", long, Reason::Malformed),
        ("oversize", vec![0u8; 4000], Reason::Malformed),
        (
            "undefined flag",
            edit(6, &0x8000u16.to_le_bytes()),
            Reason::Malformed,
        ),
        ("reserved byte", edit(27, &[9]), Reason::Malformed),
        (
            "session 0",
            edit(28, &0u32.to_le_bytes()),
            Reason::Malformed,
        ),
        (
            "non-unit quaternion",
            edit(56, &2.0f64.to_le_bytes()),
            Reason::Malformed,
        ),
        (
            "6 joints for a 7-joint robot",
            six_joints.to_bytes().to_vec(),
            Reason::Malformed,
        ),
        ("empty", Vec::new(), Reason::Truncated),
        ("cut in the header", good[..100].to_vec(), Reason::Truncated),
        ("cut in q", good[..n - 8].to_vec(), Reason::Truncated),
        (
            "version 1",
            edit(4, &1u16.to_le_bytes()),
            Reason::WrongVersion,
        ),
        (
            "version 3",
            edit(4, &3u16.to_le_bytes()),
            Reason::WrongVersion,
        ),
        (
            "version 0",
            edit(4, &0u16.to_le_bytes()),
            Reason::WrongVersion,
        ),
        (
            "NaN in q",
            edit(200, &f64::NAN.to_le_bytes()),
            Reason::NonFinite,
        ),
        (
            "inf position",
            edit(40, &f64::INFINITY.to_le_bytes()),
            Reason::NonFinite,
        ),
        (
            "NaN object",
            edit(136, &f64::NAN.to_le_bytes()),
            Reason::NonFinite,
        ),
        (
            "-inf time stamp",
            edit(16, &f64::NEG_INFINITY.to_le_bytes()),
            Reason::NonFinite,
        ),
        (
            "NaN velocity",
            edit(88, &f64::NAN.to_le_bytes()),
            Reason::NonFinite,
        ),
    ];
    for (what, bytes, reason) in &cases {
        // a bad message alone in its cycle: the next command is the safe one, flagged
        h.send_raw(bytes);
        let c = h.wait_for(WAIT, |c| c.reason != Reason::Ok);
        assert_eq!(c.reason, *reason, "{what}");
        assert!(c.y().iter().chain(&c.vehicle_reference).all(|v| *v == 0.0));
        assert_eq!(c.answers, seq, "{what}: nothing new accepted");
        // and the loop goes on
        seq += 1;
        let _ = ok_for(&mut h, &state(seq));
    }
    let f = h.finish();
    let c = f.summary.counters;
    let count = |r: Reason| cases.iter().filter(|x| x.2 == r).count() as u64;
    assert_eq!(c.malformed, count(Reason::Malformed));
    assert_eq!(c.truncated, count(Reason::Truncated));
    assert_eq!(c.wrong_version, count(Reason::WrongVersion));
    assert_eq!(c.non_finite, count(Reason::NonFinite));
    assert_eq!(c.accepted, seq);
    assert_eq!(c.controller_errors, 0);
    for r in [
        Reason::Malformed,
        Reason::Truncated,
        Reason::WrongVersion,
        Reason::NonFinite,
    ] {
        assert!(c.unsafe_by_reason[r.code() as usize] >= count(r), "{r}");
    }
}

#[test]
fn replayed_and_out_of_order_states_are_dropped_and_counted() {
    let mut h = Harness::start(config(200.0));
    let _ = ok_for(&mut h, &state(5));
    for (s, what) in [(5, "replayed"), (3, "out of order"), (0, "zero")] {
        h.client.send(&state(s)).unwrap();
        let c = h.wait_for(WAIT, |c| c.reason != Reason::Ok);
        assert_eq!(c.reason, Reason::Sequence, "{what}");
        assert_eq!(c.answers, 5);
        assert_eq!(c.received, 5);
    }
    let _ = ok_for(&mut h, &state(6));
    // a replay of an older message byte for byte
    h.send_raw(&h.stamped(state(6)).to_bytes());
    h.wait_reason(Reason::Sequence);
    let _ = ok_for(&mut h, &state(1000));
    let c = h.finish().summary.counters;
    assert_eq!((c.replayed, c.out_of_order), (2, 2));
    assert_eq!(c.accepted, 3);
}

#[test]
fn foreign_senders_are_ignored_and_counted() {
    let mut h = Harness::start(config(200.0));
    let _ = ok_for(&mut h, &state(1));
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    for s in [50, 51, 52] {
        stranger.send_to(&state(s).to_bytes(), h.server).unwrap();
    }
    stranger.send_to(b"junk", h.server).unwrap();
    // nothing of it is taken: commands still answer state 1, and 2 is newer than the last
    // (the loop reads the socket in order: state 2 comes after the stranger's)
    std::thread::sleep(Duration::from_millis(50));
    if let Some(c) = h.client.latest().unwrap() {
        assert_eq!(c.answers, 1);
        assert_eq!(c.received, 1);
    }
    let _ = ok_for(&mut h, &state(2));
    // the stranger gets nothing back
    stranger
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let mut buf = [0u8; 512];
    assert!(stranger.recv_from(&mut buf).is_err());
    let c = h.finish().summary.counters;
    assert_eq!(c.foreign, 4);
    assert_eq!(c.accepted, 2);
    assert_eq!(c.rejected(), 0);
}

#[test]
fn a_silent_peer_goes_stale_and_recovers() {
    let mut cfg = config(200.0);
    cfg.state_timeout = Duration::from_millis(60);
    let mut h = Harness::start(cfg);
    let accepted = ok_for(&mut h, &state(1));
    let c = h.wait_reason(Reason::Stale);
    // on the loop's own clock: stale only after the timeout
    let waited = c.time - accepted.time;
    assert!(waited > 0.06, "stale after {waited} s");
    assert_eq!(c.answers, 1);
    assert!(c.y().iter().all(|v| *v == 0.0));
    let _ = ok_for(&mut h, &state(2));
    h.wait_reason(Reason::Stale);
    let c = h.finish().summary.counters;
    assert_eq!(c.stale, 2);
    assert!(c.unsafe_by_reason[Reason::Stale.code() as usize] >= 2);
}

#[test]
fn an_old_or_missing_object_pose_is_unsafe() {
    let mut cfg = config(200.0);
    cfg.max_object_age = Duration::from_millis(200);
    cfg.state_timeout = Duration::from_secs(2);
    let mut h = Harness::start(cfg);

    // not seen yet
    let mut s = state(1);
    s.object = None;
    assert_eq!(s.flags() & state_flags::OBJECT, 0);
    h.client.send(&s).unwrap();
    assert_eq!(h.wait_reason(Reason::NoObject).answers, 1);

    // seen 0.5 s before the state: too old
    let mut s = state(2);
    let o = s.object.unwrap();
    s.timestamp = 10.0;
    s.object = Some(Object {
        pose: o.pose,
        timestamp: 9.5,
    });
    h.client.send(&s).unwrap();
    assert_eq!(h.wait_reason(Reason::ObjectStale).answers, 2);

    // 0.15 s old: fine, until the state has been held 0.05 s more
    s.sequence = 3;
    s.object = Some(Object {
        pose: o.pose,
        timestamp: 9.85,
    });
    let ok = ok_for(&mut h, &s);
    // on the loop's clock: after 0.05 s held (and before the 2 s of the state timeout,
    // which would say `stale` instead)
    let c = h.wait_reason(Reason::ObjectStale);
    let held = c.time - ok.time;
    assert!(held > 0.049, "object stale after {held} s held");
    assert_eq!(c.answers, 3);
    let c = h.finish().summary.counters;
    assert_eq!(c.no_object, 1);
    assert_eq!(c.object_stale, 2);
}

#[test]
fn the_newest_of_the_pending_states_is_used() {
    // a slow loop, so the three land in one cycle (half a second to send them in)
    let mut h = Harness::start(config(2.0));
    h.wait_reason(Reason::NoState);
    for s in [10, 12, 11] {
        h.client.send(&state(s)).unwrap();
    }
    let c = h.wait_for(WAIT, |c| c.answers > 0);
    assert_eq!(c.answers, 12);
    assert_eq!(
        c.reason,
        Reason::Ok,
        "a stale duplicate does not spoil a newer state"
    );
    let c = h.finish().summary.counters;
    assert_eq!(c.accepted, 2); // 10, then 12 (11 came after 12)
    assert_eq!(c.out_of_order, 1);
    assert_eq!(c.steps, 1);
}

#[test]
fn a_state_the_controller_rejects_gives_a_controller_error() {
    let mut h = Harness::start(config(200.0));
    // finite but far beyond any magnitude the solver accepts
    let mut s = state(1);
    s.vehicle.position = [1e300, -1e300, 1e300];
    if let Some(o) = s.object.as_mut() {
        o.pose.position = [-1e300, 1e300, -1e300];
    }
    h.client.send(&s).unwrap();
    let c = h.wait_for(WAIT, |c| c.answers == 1);
    assert_eq!(c.reason, Reason::ControllerError, "{c:?}");
    let _ = ok_for(&mut h, &state(2));
    let c = h.finish().summary.counters;
    assert_eq!(c.controller_errors, 1);
}

#[test]
fn the_receive_buffer_rejects_rather_than_cuts() {
    // a valid state followed by bytes: too long, whatever the buffer
    let mut h = Harness::start(config(200.0));
    let _ = ok_for(&mut h, &state(1));
    let mut b = state(2).to_bytes().to_vec();
    b.resize(STATE_MAX * 2 + 10, 0);
    h.send_raw(&b);
    h.wait_reason(Reason::Malformed);
    assert_eq!(h.finish().summary.counters.malformed, 1);
}

#[test]
fn an_action_fades_in_from_the_first_state() {
    let norm = |c: &tpik_rt::Command| c.y().iter().map(|v| v * v).sum::<f64>().sqrt();
    let mut plain = Harness::start(config(200.0));
    let without = plain.client.exchange(&state(1), WAIT).unwrap();
    drop(plain);
    let mut cfg = config(200.0);
    cfg.action = Some("grasp".into());
    let mut h = Harness::start(cfg);
    let with = h.client.exchange(&state(1), WAIT).unwrap();
    assert_eq!((without.reason, with.reason), (Reason::Ok, Reason::Ok));
    // at the switch the action's own levels are at 0: another `y` than without the action
    assert!(norm(&without) > 0.01, "{without:?}");
    assert!(
        distance(&with, &without) > 1e-3 * norm(&without),
        "{with:?}"
    );
    // the transition follows the states' time stamps (2 s in the shipped stack), not the
    // loop's clock: 3 s later by the sender's clock it is over, however fast they came
    let mut later = state(2);
    later.timestamp += 3.0;
    if let Some(o) = later.object.as_mut() {
        o.timestamp += 3.0;
    }
    let done = h.client.exchange(&later, WAIT).unwrap();
    assert_eq!(done.reason, Reason::Ok);
    assert!(
        (norm(&done) - norm(&without)).abs() < 1e-6 * norm(&without),
        "{done:?} vs {without:?}"
    );
}

fn norm(c: &tpik_rt::Command) -> f64 {
    c.y().iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn distance(a: &tpik_rt::Command, b: &tpik_rt::Command) -> f64 {
    a.y()
        .iter()
        .zip(b.y())
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// `state(seq)` measured `dt` seconds later on the sender's clock (the object seen then).
fn at(seq: u64, dt: f64) -> State {
    let mut s = state(seq);
    s.timestamp += dt;
    if let Some(o) = s.object.as_mut() {
        o.timestamp += dt;
    }
    s
}

/// The robot's process restarts (a new socket on the same address, a new session, sequence
/// numbers from 1 again, far below the last the loop accepted) and keeps sending one state
/// per 10 ms: it is answered again once the old session has been silent for the state
/// timeout, with no restart of the loop. The old session's datagrams, duplicated or late,
/// are refused from then on, even once the new session is stale.
#[test]
fn a_restarted_robot_is_answered_again_and_its_old_datagrams_are_refused() {
    let timeout = 0.3;
    let mut cfg = config(200.0);
    cfg.state_timeout = Duration::from_secs_f64(timeout);
    let mut h = Harness::start(cfg);
    let old_session = h.client.session();
    let old: Vec<Vec<u8>> = [1, 2, 3, 1000]
        .iter()
        .map(|&seq| h.stamped(state(seq)).to_bytes().to_vec())
        .collect();
    let mut last = None;
    for seq in [1, 2, 3, 1000] {
        last = Some(ok_for(&mut h, &state(seq)));
    }
    let last = last.unwrap();
    assert_eq!(last.session, old_session.get());

    h.restart_client();
    let new_session = h.client.session();
    assert_ne!(new_session, old_session);
    let deadline = Instant::now() + WAIT;
    let mut seq = 0;
    let first = loop {
        seq += 1;
        match h.client.exchange(&state(seq), Duration::from_millis(10)) {
            Ok(c) if c.reason == Reason::Ok && c.answers == seq => break c,
            Ok(_) | Err(ClientError::Timeout { .. }) => {}
            Err(e) => panic!("{e}"),
        }
        assert!(
            Instant::now() < deadline,
            "the restarted robot is not answered after {seq} states"
        );
    };
    assert_eq!(first.session, new_session.get());
    assert!(first.fresh);
    assert_eq!(first.received, seq, "the new session's own numbers");
    // on the loop's clock: not before the old session was stale (it was live until then)
    let waited = first.time - last.time;
    assert!(
        waited > timeout,
        "the new session took over after {waited} s"
    );

    // the old session's datagrams now, each just after a state of the new one: duplicates,
    // and one never seen (a late one). Refused: the zero command, still the new session's
    // (`stale` instead of `session` should this thread have stalled past the timeout).
    let mut late = h.stamped(state(1001));
    late.session = old_session.get();
    for (what, bytes) in [
        ("a duplicate of the old session's last", old[3].clone()),
        ("an old one", old[0].clone()),
        ("a late one", late.to_bytes().to_vec()),
    ] {
        seq += 1;
        let _ = ok_for(&mut h, &state(seq));
        h.send_raw(&bytes);
        let c = h.wait_for(WAIT, |c| c.reason != Reason::Ok);
        assert!(
            matches!(c.reason, Reason::Session | Reason::Stale),
            "{what}: {c:?}"
        );
        assert_eq!((c.session, c.answers), (new_session.get(), seq), "{what}");
        assert!(c.y().iter().all(|v| *v == 0.0));
    }
    // a session left is never taken back, even with the new one stale (the watchdog's
    // `stale` is what the command says then): the new session goes on with its next state
    h.wait_reason(Reason::Stale);
    late.sequence += 1;
    h.send_raw(&late.to_bytes());
    seq += 1;
    let c = ok_for(&mut h, &state(seq));
    assert_eq!(c.session, new_session.get());
    let c = h.finish().summary.counters;
    assert_eq!(c.sessions, 2, "{c:?}");
    assert!(c.session >= 4, "{c:?}");
    assert_eq!((c.replayed, c.out_of_order), (0, 0), "{c:?}");
    assert!(c.accepted >= 4 + 5, "{c:?}");
}

/// A live session is not taken over: a state of another session is refused while the
/// current one sends (its states accepted within the state timeout).
#[test]
fn a_live_session_is_not_taken_over() {
    let mut cfg = config(200.0);
    cfg.state_timeout = Duration::from_secs(5);
    let mut h = Harness::start(cfg);
    let _ = ok_for(&mut h, &state(1));
    let mut intruder = state(2);
    intruder.session = h.client.session().get().wrapping_add(1).max(1);
    h.send_raw(&intruder.to_bytes());
    let c = h.wait_reason(Reason::Session);
    assert_eq!((c.session, c.answers), (h.client.session().get(), 1));
    let _ = ok_for(&mut h, &state(2));
    let c = h.finish().summary.counters;
    assert_eq!((c.sessions, c.session, c.accepted), (1, 1, 2));
}

/// A new session starts from the controller as it was at start-up: `--action` fades in
/// again from the new session's first state, on its clock (a restarted robot's clock starts
/// again too), exactly as it did for the first session.
#[test]
fn a_new_session_starts_the_controller_afresh() {
    let mut cfg = config(200.0);
    cfg.action = Some("grasp".into());
    cfg.state_timeout = Duration::from_millis(50);
    let mut h = Harness::start(cfg);
    // the first session: its clock at 100 s
    let a0 = ok_for(&mut h, &at(1, 100.0));
    let a3 = ok_for(&mut h, &at(2, 103.0));
    // the action fades in: another `y` at its start than 3 s later (2 s transition)
    assert!(distance(&a0, &a3) > 1e-3 * norm(&a3), "{a0:?} vs {a3:?}");
    h.restart_client();
    // wait for the old session to be stale, so that the first state taken over is ours
    h.wait_reason(Reason::Stale);
    // the new session's clock starts at 0
    let b0 = ok_for(&mut h, &at(1, 0.0));
    let b3 = ok_for(&mut h, &at(2, 3.0));
    assert_eq!(b0.session, h.client.session().get());
    assert!(distance(&b0, &a0) < 1e-9, "at its start: {b0:?} vs {a0:?}");
    assert!(distance(&b3, &a3) < 1e-9, "3 s later: {b3:?} vs {a3:?}");
    assert_eq!(h.finish().summary.counters.sessions, 2);
}

#[test]
fn a_client_takes_no_moving_command_of_another_session() {
    let mut h = Harness::start(config(200.0));
    let c = ok_for(&mut h, &state(1));
    assert_eq!(c.session, h.client.session().get());
    // the same socket, another session (the robot behind a bridge restarted): the loop's
    // held commands of the old session are skipped, the zero ones still come through
    h.client.new_session();
    let old = c.session;
    let c = h.wait_for(WAIT, |_| true);
    assert_eq!((c.reason, c.session), (Reason::Stale, old), "{c:?}");
}
