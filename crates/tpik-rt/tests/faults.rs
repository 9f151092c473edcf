//! Faults on the wire: the loop and its robot, and two cooperating agents, talking through a
//! link that loses, delays, jitters, duplicates, reorders and corrupts datagrams
//! (`impairment`, netem's faults in user space, seeded, with a record of what it did).
//!
//! Each test runs the link clean, then faulty, then cut, then clean again, and shows:
//! - every counter of the receiving end equals what the link did: the loop's accepted,
//!   replayed, out-of-order, malformed and wrong-version states, the client's commands and
//!   invalid ones, an agent's received, late and rejected coordination messages, each
//!   recomputed from the link's record by the rules of PROTOCOL.md (not by the loop's code);
//! - the mission completes (the kinematic robot's end-effector reaches the grasp) or the
//!   loop holds safely (zero commands once the state is stale; an agent that no longer hears
//!   its peer says so and holds the object);
//! - nothing allocates in the loop's thread, and the loop recovers once the faults stop.
//!
//! No wall-time assertion: waits are bounds on events that must happen.

mod common;
mod impairment;

use std::time::{Duration, Instant};

use common::{Harness, agent_config, at, config, workspace};
use impairment::{Delivered, Faults, Link};
use tpik_core::dynamic;
use tpik_rt::plant::Kinematic;
use tpik_rt::protocol::{Coordination, Reason};
use tpik_rt::timing::Ticker;

const WAIT: Duration = Duration::from_secs(10);

/// The faults of the faulty phase: netem's `loss 10% duplicate 5% corrupt 3% delay 20ms
/// 15ms reorder 5%`.
fn faulty() -> Faults {
    Faults {
        loss: 0.1,
        duplicate: 0.05,
        corrupt: 0.03,
        delay: Duration::from_millis(20),
        jitter: Duration::from_millis(15),
        reorder: 0.05,
    }
}

/// The coordination link's faulty phase: its messages are 0.1 s apart, so only a delay that
/// spreads wider than that reorders them (an acoustic modem's latency is of that order);
/// more corruption, for the few messages there are.
fn faulty_coordination() -> Faults {
    Faults {
        loss: 0.1,
        duplicate: 0.1,
        corrupt: 0.1,
        delay: Duration::from_millis(150),
        jitter: Duration::from_millis(120),
        reorder: 0.1,
    }
}

/// What a receiver must have counted of the datagrams a direction delivered, by the
/// protocol's rules: a flip in the magic (bits 0-31) makes a message that is not one, a flip
/// in the version (bits 32-47) one of another version; an intact one is newer than the
/// newest taken (taken), equal to it (a replay), or older (out of order). `order[i]` is the
/// position, in its sender's order, of the `i`-th datagram the link received.
#[derive(Debug, Default, PartialEq)]
struct Expected {
    delivered: u64,
    taken: u64,
    replayed: u64,
    older: u64,
    not_a_message: u64,
    wrong_version: u64,
}

fn expected(delivered: &[Delivered], order: impl Fn(usize) -> u64) -> Expected {
    let mut e = Expected::default();
    let mut newest = None;
    for d in delivered {
        e.delivered += 1;
        match d.flipped {
            Some(bit) if bit < 32 => e.not_a_message += 1,
            Some(_) => e.wrong_version += 1,
            None => {
                let k = order(d.index);
                match newest {
                    Some(n) if k == n => e.replayed += 1,
                    Some(n) if k < n => e.older += 1,
                    _ => {
                        e.taken += 1;
                        newest = Some(k);
                    }
                }
            }
        }
    }
    e
}

/// The link's faults were exercised: duplicates, overtaking and corruption reached the
/// receiver (both kinds of corruption where it counts them apart).
fn assert_exercised(e: &Expected, what: &str, apart: bool) {
    let corrupted = if apart {
        e.not_a_message > 0 && e.wrong_version > 0
    } else {
        e.not_a_message + e.wrong_version > 0
    };
    assert!(
        e.replayed > 0 && e.older > 0 && corrupted,
        "{what}: the seed did not exercise every fault: {e:?}"
    );
}

#[test]
fn the_robot_s_link_faulty_then_cut_then_clean_is_counted_exactly_and_the_grasp_completes() {
    let mut link = Link::bind();
    let facing_loop = link.facing_b();
    let mut h = Harness::start_routed(config(200.0), Some(facing_loop), |client, server| {
        link.start(client, server, 27);
        link.facing_a()
    });
    let (robot, names) = dynamic::load(workspace().join("urdf/trident.urdf")).unwrap();
    let ee = names.frame("end_effector").unwrap();

    // the robot: a state every 10 ms, 30 ms of its own time each (3x real time), applying
    // the newest command it has (standing still without one)
    let mut k = Kinematic::trident();
    k.drift_radius = 0.0;
    let mut ticker = Ticker::new(Duration::from_millis(10), Duration::from_micros(200));
    let mut seq = 0u64;
    let mut commands = 0u64;
    let mut stale_seen = false;
    let mut moved_while_stale = false;
    // clean, faulty, the robot's states cut (0.5 s at least, five times the state timeout),
    // clean
    let phases = [
        (100, Faults::NONE, Faults::NONE),
        (600, faulty(), faulty()),
        (50, Faults::CUT, Faults::NONE),
        (300, Faults::NONE, Faults::NONE),
    ];
    for (n, up, down) in phases {
        link.set_ab(up);
        link.set_ba(down);
        // the cut lasts its states and until the robot has seen the loop go stale
        let cut = up == Faults::CUT;
        let bound = Instant::now() + WAIT;
        let mut sent = 0;
        while sent < n || (cut && !stale_seen) {
            assert!(
                Instant::now() < bound,
                "the loop did not go stale while cut"
            );
            sent += 1;
            ticker.wait();
            let mut newest: Option<tpik_rt::Command> = None;
            while let Some(c) = h.client.try_recv().unwrap() {
                commands += 1;
                if newest.is_none_or(|n| c.sequence > n.sequence) {
                    newest = Some(c);
                }
            }
            if let Some(c) = newest.filter(|_| cut) {
                if c.reason == Reason::Stale {
                    stale_seen = true;
                } else if stale_seen && c.is_ok() {
                    moved_while_stale = true;
                }
            }
            k.advance(newest.as_ref(), 0.03);
            seq += 1;
            h.client.send(&k.state(seq)).unwrap();
            ticker.advance(Instant::now());
        }
    }
    // everything through, then one more state answered: the loop has read every datagram
    let up = link.settle_ab(seq as usize, WAIT);
    seq += 1;
    h.client.send(&k.state(seq)).unwrap();
    let mut newest_command;
    let until = Instant::now() + WAIT;
    loop {
        assert!(Instant::now() < until, "the last state was not answered");
        let Some(cmd) = h.client.recv(Duration::from_millis(50)).unwrap() else {
            continue;
        };
        commands += 1;
        newest_command = cmd.sequence;
        if cmd.answers == seq {
            assert_eq!(cmd.reason, Reason::Ok, "{cmd:?}");
            break;
        }
    }
    let f = h.stop_loop();
    let c = f.summary.counters;

    // the loop's counters, exactly what the link did (state n was the robot's n-th send)
    let e = expected(&link.settle_ab(seq as usize, WAIT).delivered, |i| {
        i as u64 + 1
    });
    println!(
        "robot to loop: {} sent, {} lost, {} duplicated, {} corrupted, {} reordered; {e:?}",
        up.received, up.lost, up.duplicated, up.corrupted, up.reordered
    );
    assert_exercised(&e, "robot to loop", true);
    assert!(
        up.lost > 50 && up.reordered > 0 && up.duplicated > 0,
        "{up:?}"
    );
    assert_eq!(c.datagrams, e.delivered, "{c:?} {e:?}");
    assert_eq!(c.accepted, e.taken, "{c:?} {e:?}");
    assert_eq!(c.replayed, e.replayed, "{c:?} {e:?}");
    assert_eq!(c.out_of_order, e.older, "{c:?} {e:?}");
    assert_eq!(c.malformed, e.not_a_message, "{c:?} {e:?}");
    assert_eq!(c.wrong_version, e.wrong_version, "{c:?} {e:?}");
    assert_eq!(
        (c.truncated, c.non_finite, c.foreign, c.session, c.sessions),
        (0, 0, 0, 0, 1),
        "{c:?}"
    );
    assert_eq!(c.controller_errors, 0, "{c:?}");

    // the client's: every command the link delivered was read (taken or counted invalid)
    let down = link.settle_ba(c.commands as usize, WAIT);
    while let Some(cmd) = h.client.try_recv().unwrap() {
        commands += 1;
        newest_command = newest_command.max(cmd.sequence);
    }
    let corrupted_down = down
        .delivered
        .iter()
        .filter(|d| d.flipped.is_some())
        .count() as u64;
    println!(
        "loop to robot: {} sent, {} lost, {} duplicated, {} corrupted, {} reordered",
        down.received, down.lost, down.duplicated, down.corrupted, down.reordered
    );
    assert!(corrupted_down > 0 && down.lost > 0, "{down:?}");
    assert_eq!(
        commands + h.client.invalid + h.client.other_session,
        down.delivered.len() as u64,
        "{down:?}"
    );
    assert_eq!(h.client.invalid, corrupted_down);
    assert_eq!(h.client.other_session, 0);
    assert_eq!(
        newest_command, c.commands,
        "the last command sent reached the robot"
    );

    // held safely while cut: stale, then zero until the states came back
    assert!(stale_seen && !moved_while_stale);
    assert!(c.stale >= 1, "{c:?}");
    // nothing allocated in the loop; the grasp reached through all of it
    assert_eq!(f.thread_allocations, 0, "the loop's thread allocated");
    let p = robot.pose(ee, k.q(), &k.vehicle).unwrap();
    let err = (p.translation.vector - k.grasp().translation.vector).norm();
    println!("end-effector {err:.4} m from the grasp; {} stale", c.stale);
    assert!(err < 0.05, "end-effector {err} m from the grasp");
}

#[test]
fn two_agents_link_faulty_then_cut_then_clean_is_counted_exactly_and_the_hold_recovers() {
    let mut link = Link::bind();
    // each agent's peer the link's side facing it
    let mut a = Harness::start(agent_config(0, link.facing_a()));
    let mut b = Harness::start(agent_config(1, link.facing_b()));
    link.start(a.coop.unwrap(), b.coop.unwrap(), 28);

    // both robots at 20 states a second of a shared clock, paced at real time; the agents
    // send one message per 0.1 s. Clean 2 s, faulty 8 s, cut 4 s (twice the policy's stale
    // bound), clean 4 s.
    let mut ticker = Ticker::new(Duration::from_millis(50), Duration::from_micros(500));
    let mut seq = 0u64;
    let phases = [
        (40, Faults::NONE),
        (160, faulty_coordination()),
        (80, Faults::CUT),
        (80, Faults::NONE),
    ];
    // how many messages each direction had received when the cut ended
    let mut after_cut = (0, 0);
    let mut cut = false;
    for (n, faults) in phases {
        link.set(faults);
        if cut {
            after_cut = (link.ab().received, link.ba().received);
        }
        cut = faults == Faults::CUT;
        for _ in 0..n {
            ticker.wait();
            seq += 1;
            let s = at(seq, 0.05 * seq as f64);
            a.client.send(&s).unwrap();
            b.client.send(&s).unwrap();
            for h in [&mut a, &mut b] {
                let c = h.client.answer(seq, WAIT).unwrap();
                assert_eq!(
                    c.reason,
                    Reason::Ok,
                    "an agent's state answered unsafe: {c:?}"
                );
            }
            ticker.advance(Instant::now());
        }
    }
    let (fa, fb) = (a.finish(), b.finish());
    let (ca, cb) = (fa.summary.counters, fb.summary.counters);
    let ab = link.settle_ab(ca.coop_sent as usize, WAIT);
    let ba = link.settle_ba(cb.coop_sent as usize, WAIT);
    assert!(
        ab.lost > 0 && ab.duplicated > 0 && ab.reordered > 0,
        "{ab:?}"
    );

    // each agent's counts, from what the link delivered to it (the i-th message its peer
    // sent is the i-th the link received, and carries the peer's i-th time)
    for (what, c, record) in [("b to a", &ca, &ba), ("a to b", &cb, &ab)] {
        let e = expected(&record.delivered, |i| i as u64);
        println!(
            "{what}: {} sent, {} lost, {} duplicated, {} corrupted, {} reordered; {e:?}",
            record.received, record.lost, record.duplicated, record.corrupted, record.reordered
        );
        assert_exercised(&e, what, false);
        assert_eq!(c.coop_received, e.taken, "{what}: {c:?} {e:?}");
        assert_eq!(c.coop_late, e.replayed + e.older, "{what}: {c:?} {e:?}");
        assert_eq!(
            c.coop_rejected,
            e.not_a_message + e.wrong_version,
            "{what}: {c:?} {e:?}"
        );
        assert_eq!(
            (c.coop_foreign, c.recv_errors, c.send_errors),
            (0, 0, 0),
            "{what}"
        );
        assert_eq!((c.controller_errors, c.accepted), (0, seq), "{what}: {c:?}");
    }
    assert_eq!(fa.thread_allocations, 0, "agent a's loop allocated");
    assert_eq!(fb.thread_allocations, 0, "agent b's loop allocated");

    // held safely: the first message through after the cut says its sender no longer hears
    // and holds; the clean phase brings both back to hearing at full speed
    for (what, record, first) in [("a", &ab, after_cut.0), ("b", &ba, after_cut.1)] {
        let decode = |d: &Delivered| Coordination::decode(&d.bytes).unwrap().0;
        let after = record.delivered.iter().find(|d| d.index >= first).unwrap();
        let after = decode(after);
        assert!(
            !after.hearing && after.hold < 1.0,
            "{what} after the cut: {after:?}"
        );
        let last = decode(record.delivered.last().unwrap());
        assert!(
            last.hearing && last.hold == 1.0,
            "{what} at the end: {last:?}"
        );
    }
}
