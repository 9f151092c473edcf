//! No heap after start-up: a counting global allocator (per thread) around
//! `AnyController::step` alone, and around the whole loop running in-process for thousands
//! of cycles against a closed-loop kinematic client, bad messages, periodic reports and a
//! restart of the robot (a new session, a fresh controller swapped in) included.

mod common;

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use common::{Harness, config, workspace};
use nalgebra::Isometry3;
use tpik_core::dynamic;
use tpik_rt::alloc::{self, Counting};
use tpik_rt::plant::Kinematic;
use tpik_rt::protocol::{Pose, Reason};
use tpik_rt::timing::Ticker;

#[global_allocator]
static ALLOCATOR: Counting = Counting;

#[test]
fn the_counter_counts() {
    let before = alloc::thread();
    let v = std::hint::black_box(vec![1u8; 100]);
    assert_eq!(alloc::thread() - before, 1);
    drop(v);
    assert!(alloc::installed());
}

#[test]
fn any_controller_step_does_not_allocate() {
    let (robot, names) = dynamic::load(workspace().join("urdf/trident.urdf")).unwrap();
    let stack = tpik_core::config::load(workspace().join("config/trident.toml")).unwrap();
    let mut c = robot.controller(&stack, &names, "trident.toml").unwrap();
    let mut k = Kinematic::trident();
    let mut y = [0.0; 13];
    let dt = 0.01;
    // warm once (nothing lazy should remain, but the count starts after it)
    let s = k.state(0);
    let object = s.object.unwrap().pose.to_isometry();
    c.step(
        s.q(),
        s.vehicle.to_isometry(),
        object,
        s.velocity,
        0.0,
        &mut y,
    )
    .unwrap();
    let before = alloc::thread();
    let mut errors = 0;
    for i in 1..3000u64 {
        let s = k.state(i);
        let object = s
            .object
            .map_or(Isometry3::identity(), |o| o.pose.to_isometry());
        match c.step(
            s.q(),
            s.vehicle.to_isometry(),
            object,
            s.velocity,
            k.time,
            &mut y,
        ) {
            Ok(_) => {
                let mut cmd = tpik_rt::Command::zero(13, Reason::Ok).unwrap();
                cmd.y_mut().copy_from_slice(&y);
                k.advance(Some(&cmd), dt);
            }
            Err(_) => errors += 1,
        }
    }
    // the error path too: a state the solver rejects
    let far = |x: f64| {
        Pose {
            position: [x, -x, x],
            ..Pose::IDENTITY
        }
        .to_isometry()
    };
    assert!(
        c.step(k.q(), far(1e300), far(-1e300), None, 40.0, &mut y)
            .is_err()
    );
    assert_eq!(alloc::thread() - before, 0, "AnyController::step allocated");
    assert_eq!(errors, 0);
    // and it did reach for the box: the end-effector near the grasp pose
    let ee = names.frame("end_effector").unwrap();
    let p = robot.pose(ee, k.q(), &k.vehicle).unwrap();
    let err = (p.translation.vector - k.grasp().translation.vector).norm();
    assert!(err < 0.1, "end-effector {err} m from the grasp after 30 s");
}

#[test]
fn the_loop_does_not_allocate() {
    let mut cfg = config(1000.0);
    cfg.report_every = Some(Duration::from_millis(500));
    let mut h = Harness::start(cfg);
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    let client_allocations;
    {
        // the robot: 1 kHz, integrating each newest command, with a bad message now and then
        let mut k = Kinematic::trident();
        let mut ticker = Ticker::new(Duration::from_millis(1), Duration::from_micros(50));
        let before = alloc::thread();
        // 4000 states (4 s unless the machine stalls us), whatever the load
        let until = Instant::now() + Duration::from_secs(30);
        let mut seq = 0;
        let mut sequence = 0;
        let mut last = None;
        while seq < 4000 && Instant::now() < until {
            ticker.wait();
            if seq == 2000 {
                // the robot restarts: silent until the loop says its session is stale,
                // then a new session numbering from 1 again
                while Instant::now() < until
                    && h.client
                        .recv(Duration::from_millis(50))
                        .unwrap()
                        .is_none_or(|c| c.reason != Reason::Stale)
                {}
                h.client.new_session();
                sequence = 0;
                last = None;
            }
            if let Some(c) = h.client.latest().unwrap() {
                last = Some(c);
            }
            k.advance(last.as_ref(), 0.001);
            seq += 1;
            sequence += 1;
            let s = h.stamped(k.state(sequence));
            match seq % 500 {
                100 => h.send_raw(&s.to_bytes()[..50]),
                200 => {
                    h.client.send(&s).unwrap();
                    h.client.send(&s).unwrap();
                }
                300 => {
                    stranger.send_to(&s.to_bytes(), h.server).unwrap();
                }
                _ => h.client.send(&s).unwrap(),
            }
            ticker.advance(Instant::now());
        }
        client_allocations = alloc::thread() - before;
    }
    // the last state read before the loop stops
    std::thread::sleep(Duration::from_millis(20));
    let f = h.finish();
    let s = f.summary;
    // at least the client's 4 s on the loop's clock; how many cycles ran in them depends
    // on the machine's load, that every state was taken (below) does not
    assert!(
        s.elapsed >= 4.0 && s.cycles > 0,
        "{} cycles in {} s",
        s.cycles,
        s.elapsed
    );
    assert_eq!(f.thread_allocations, 0, "the loop's thread allocated");
    assert_eq!(s.allocations, Some(0));
    assert_eq!(client_allocations, 0, "the client allocated");
    assert!(f.reports.len() >= 6, "{} periodic reports", f.reports.len());
    let c = s.counters;
    // every 500th state cut, every 500th sent twice, every 500th sent by a stranger
    assert_eq!(c.accepted, 4000 - 8 - 8);
    assert_eq!((c.truncated, c.replayed, c.foreign), (8, 8, 8), "{c:?}");
    assert_eq!(c.controller_errors, 0);
    // the restart: a second session, taken over at once (the first was stale)
    assert_eq!((c.sessions, c.session), (2, 0), "{c:?}");
    // two states landing in one cycle: both accepted, the newer one stepped
    assert!(c.steps <= c.accepted && c.steps > 0, "{c:?}");
}
