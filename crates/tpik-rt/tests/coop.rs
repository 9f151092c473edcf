//! The loop as one agent of two (`--agent`), its peer played by the test over loopback UDP:
//! the agent sends one coordination message per link period of the states' clock, holds
//! (and says it does not hear) until its peer speaks, ramps up once both hear each other,
//! and counts what it cannot use (foreign, invalid, its own number, late) without ever
//! answering a state unsafe for it.

mod common;

use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use common::{Harness, agent_config, at};
use nalgebra::{Matrix6, Vector6};
use tpik_core::coop::Message;
use tpik_rt::protocol::{Coordination, Reason};

const WAIT: Duration = Duration::from_secs(5);

fn peer_message(agent: u8, seq: u32, time: f64) -> Vec<u8> {
    Coordination(Message {
        agent,
        seq,
        time,
        velocity: Vector6::new(0.02, 0.0, 0.0, 0.0, 0.0, 0.0),
        feasible: Matrix6::identity(),
        weight: 0.01,
        hold: 1.0,
        hearing: true,
    })
    .to_bytes()
    .to_vec()
}

/// 3 s of states every 0.05 s from `t` (the states' clock), each answered, the peer speaking
/// before every other one (every 0.1 s), its messages numbered from `first`.
fn speaking(
    h: &mut Harness,
    peer: &UdpSocket,
    coop: SocketAddr,
    seq: &mut u64,
    t: f64,
    first: u32,
) {
    let mut t = t;
    for k in 0..60 {
        *seq += 1;
        if k % 2 == 0 {
            peer.send_to(&peer_message(1, first + k, t), coop).unwrap();
        }
        let c = h.client.exchange(&at(*seq, t), WAIT).unwrap();
        assert_eq!(c.reason, Reason::Ok, "{c:?}");
        t += 0.05;
    }
}

/// The agent's messages received so far.
fn drain(peer: &UdpSocket) -> Vec<Message<f64>> {
    let mut out = Vec::new();
    let mut b = [0u8; 512];
    while let Ok((n, _)) = peer.recv_from(&mut b) {
        out.push(
            Coordination::decode(&b[..n])
                .expect("the agent's message is valid")
                .0,
        );
    }
    out
}

/// The loop as agent 0 of `config/trident_coop.toml`, its peer the returned socket, and the
/// address the agent's coordination messages come in on.
fn agent() -> (UdpSocket, Harness, SocketAddr) {
    let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
    peer.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let h = Harness::start(agent_config(0, peer.local_addr().unwrap()));
    let coop = h.coop.expect("a coordination socket");
    (peer, h, coop)
}

#[test]
fn an_agent_holds_until_its_peer_speaks_and_counts_what_it_cannot_use() {
    let (peer, mut h, coop) = agent();

    // 1 s of states every 0.05 s, the peer silent: one message per 0.1 s, holding, deaf
    let mut seq = 0;
    for k in 0..20 {
        seq += 1;
        let c = h.client.exchange(&at(seq, 0.05 * k as f64), WAIT).unwrap();
        assert_eq!(c.reason, Reason::Ok, "{c:?}");
    }
    let sent = drain(&peer);
    let times: Vec<f64> = sent.iter().map(|m| m.time).collect();
    assert_eq!(sent.len(), 10, "sent at {times:?}");
    assert!(
        sent.iter()
            .all(|m| m.agent == 0 && m.hold == 0.0 && !m.hearing)
    );
    assert!(
        (times[1] - 0.1).abs() < 1e-12 && (times[9] - 0.9).abs() < 1e-12,
        "{times:?}"
    );

    // what it cannot use: a stranger, bytes that are not a message, its own number, late
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    stranger.send_to(&peer_message(1, 0, 0.95), coop).unwrap();
    peer.send_to(b"TPKA not a message", coop).unwrap();
    peer.send_to(&peer_message(0, 0, 0.95), coop).unwrap();
    // then the peer: its message of 0.95 s, and an older one after it
    peer.send_to(&peer_message(1, 1, 0.95), coop).unwrap();
    peer.send_to(&peer_message(1, 0, 0.5), coop).unwrap();
    // the peer keeps speaking, every 0.1 s of the states' clock: the hold ramps up over 2 s
    speaking(&mut h, &peer, coop, &mut seq, 1.0, 2);
    let sent = drain(&peer);
    assert_eq!(sent.len(), 30);
    // a message says what its sender knew at its previous step: heard from 1.05 s on
    assert!(!sent[0].hearing && sent[0].hold == 0.0, "{:?}", sent[0]);
    assert!(
        sent[1..].iter().all(|m| m.hearing),
        "it hears its peer from 1 s on"
    );
    let holds: Vec<f64> = sent.iter().map(|m| m.hold).collect();
    assert!(holds.windows(2).all(|w| w[1] >= w[0]), "{holds:?}");
    assert!(holds[1] > 0.0 && holds[1] < 0.1, "{holds:?}");
    assert_eq!(*holds.last().unwrap(), 1.0, "{holds:?}");

    let f = h.finish();
    let c = &f.summary.counters;
    assert_eq!(c.steps, 80);
    assert_eq!((c.coop_sent, c.coop_foreign, c.coop_rejected), (40, 1, 2));
    assert_eq!((c.coop_received, c.coop_late), (31, 1));
    // an empty socket is the end of the pending messages, not an error
    assert_eq!(c.recv_errors, 0);
    // below full speed: the first second deaf, then the ramp's 2 s (40 steps)
    assert!((59..=61).contains(&c.coop_holding), "{}", c.coop_holding);
    // every state answered with y (the waits above let the loop go stale in between)
    assert_eq!((c.controller_errors, c.accepted), (0, 80));
    assert_eq!(f.thread_allocations, 0);
}

#[test]
fn a_restarted_robot_s_agent_forgets_its_peer_and_restarts_the_link_s_clock() {
    let (peer, mut h, coop) = agent();

    // the first session: the peer speaking every 0.1 s for 3 s, the hold at full strength
    let mut seq = 0;
    speaking(&mut h, &peer, coop, &mut seq, 0.0, 1);
    let sent = drain(&peer);
    assert_eq!(sent.last().map(|m| (m.hold, m.hearing)), Some((1.0, true)));

    // the robot restarts: a new session on another clock (its times off the old clock's
    // 0.1 s grid, and off it by more than half a state's spacing: a link clock counted from
    // anything but the session's first state would send twice in its first period), taken
    // once the old one is stale; the peer silent
    h.restart_client();
    let t0 = 50.03;
    let mut k = 0;
    let mut seq = 0;
    let first = loop {
        seq += 1;
        let s = at(seq, t0 + 0.05 * f64::from(k));
        k += 1;
        if let Ok(c) = h.client.exchange(&s, Duration::from_millis(10))
            && c.reason == Reason::Ok
            && c.answers == seq
        {
            break s.timestamp;
        }
        assert!(k < 10_000, "the restarted robot is never answered");
    };
    for _ in 0..20 {
        seq += 1;
        let c = h
            .client
            .exchange(&at(seq, t0 + 0.05 * f64::from(k)), WAIT)
            .unwrap();
        assert_eq!(c.reason, Reason::Ok, "{c:?}");
        k += 1;
    }
    let sent = drain(&peer);
    let times: Vec<f64> = sent.iter().map(|m| m.time).collect();
    // the peer forgotten: holding, deaf
    assert!(sent.iter().all(|m| m.hold == 0.0 && !m.hearing), "{sent:?}");
    // the link's clock from the new session's first state: one message per 0.1 s from it
    assert_eq!(sent.len(), 11, "{times:?}");
    for (n, time) in times.iter().enumerate() {
        assert!(
            (time - (first + 0.1 * n as f64)).abs() < 1e-9,
            "message {n} at {time}, the session began at {first}: {times:?}"
        );
    }
    let f = h.finish();
    assert_eq!(f.summary.counters.controller_errors, 0);
    assert_eq!(f.thread_allocations, 0);
}

#[test]
fn a_message_that_cannot_be_sent_is_counted_and_the_states_still_answered() {
    // a broadcast address without SO_BROADCAST: every send fails
    let mut h = Harness::start(agent_config(0, "255.255.255.255:9".parse().unwrap()));
    for seq in 1..=20 {
        let c = h
            .client
            .exchange(&at(seq, 0.05 * (seq - 1) as f64), WAIT)
            .unwrap();
        assert_eq!(c.reason, Reason::Ok, "{c:?}");
    }
    let f = h.finish();
    let c = &f.summary.counters;
    assert_eq!((c.coop_sent, c.send_errors), (0, 10), "{c:?}");
    assert_eq!(c.controller_errors, 0);
}
