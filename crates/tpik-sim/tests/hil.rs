//! Hardware in the loop: the `trident` scenario driven by the real-time loop of `tpik-rt`
//! (the binary's own loop, in a thread, at 1 kHz on loopback UDP) instead of the in-process
//! controller. It still grasps, and it does what the in-process run does: the loop's
//! controller sees the same states with the same time stamps.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use tpik_rt::{Client, Config, Runtime};
use tpik_sim::remote::Remote;
use tpik_sim::{Run, Scenario, Simulation};

// counts each thread's allocations: a loop's thread must make none once started
#[global_allocator]
static ALLOCATOR: tpik_rt::alloc::Counting = tpik_rt::alloc::Counting;

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(sim: Simulation) -> Run {
    sim.run(None, &mut |_| {})
        .unwrap_or_else(|(e, _)| panic!("{e}"))
}

#[test]
fn trident_grasps_with_the_controller_in_tpik_rt() {
    let scenario = Scenario::load("trident", &[]).unwrap();
    let local = run(Simulation::new(scenario.clone()).unwrap());

    let client = Client::bind(
        "127.0.0.1:0".parse().unwrap(),
        "127.0.0.1:9".parse().unwrap(),
    )
    .unwrap();
    let config = Config {
        model: workspace().join("urdf/trident.urdf"),
        stack: workspace().join("config/trident.toml"),
        rate: 1000.0,
        bind: "127.0.0.1:0".parse().unwrap(),
        peer: client.local_addr().unwrap(),
        report_every: None,
        action: Some("grasp".into()),
        ..Config::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let (tx, rx) = std::sync::mpsc::channel();
    let thread = std::thread::spawn(move || {
        let mut rt = Runtime::new(config).expect("the loop starts");
        tx.send(rt.local_addr().unwrap()).unwrap();
        rt.run(&flag, &mut |_| {})
    });
    let server = rx.recv_timeout(Duration::from_secs(30)).unwrap();
    let mut client = client;
    client.set_server(server);

    let mut sim = Simulation::new(scenario).unwrap();
    // a generous wait for each answer: the loop is on the same busy machine
    sim.drive_remotely(Remote::from_client(client, Duration::from_secs(10)));
    let (remote, report) = {
        let r = sim.run(None, &mut |_| {});
        stop.store(true, Ordering::Relaxed);
        let report = thread.join().unwrap();
        let run = r.unwrap_or_else(|(e, _)| panic!("{e}"));
        (run, report)
    };
    let s = &remote.summary;
    println!(
        "hardware in the loop: grasped at {:?} s (in-process {:?} s), final error {:.4} m \
         (in-process {:.4} m), {:.1} s of wall time; the loop: {} steps",
        s.grasped_at,
        local.summary.grasped_at,
        s.final_error,
        local.summary.final_error,
        remote.wall_time,
        report.counters.steps,
    );
    assert!(
        s.success,
        "not grasped through tpik-rt: final error {}",
        s.final_error
    );
    assert!(s.min_joint_margin >= 0.02, "margin {}", s.min_joint_margin);
    // the same controller on the same states: the same run, to rounding
    let (a, b) = (s.grasped_at.unwrap(), local.summary.grasped_at.unwrap());
    assert!((a - b).abs() <= 0.05, "grasped at {a} s, in-process {b} s");
    let n = remote.samples.len().min(local.samples.len());
    let mut worst = 0.0f64;
    for (r, l) in remote.samples[..n].iter().zip(&local.samples[..n]) {
        for (x, y) in r.qdot_reference.iter().zip(&l.qdot_reference) {
            worst = worst.max((x - y).abs());
        }
    }
    println!("largest difference of the joint-rate references: {worst:.2e} rad/s");
    // a self-comparison (the same controller in and out of process): the states reach the
    // loop through the protocol bit for bit (a unit quaternion is taken as sent), so the
    // runs agree to the bit (measured 2026-12-18: 0). When the decoding renormalized the
    // quaternions, the closed loop amplified those last bits over the mission to 3-6e-4
    // rad/s (growing tenfold every 0.2 s, then a jump from 1e-8 to 3e-5 at 2.46 s, a
    // discrete event of the controller taken in one run and not the other): the bound is
    // that of those days
    assert!(
        worst < 5e-4,
        "the remote run departs from the local one by {worst}"
    );
    // one state per controller step once the object is seen, each accepted and stepped
    // on, none answered unsafe
    let seen_from = remote.samples.iter().position(|s| s.vision_update).unwrap();
    let c = &report.counters;
    assert_eq!(c.steps as usize, remote.samples.len() - seen_from);
    assert_eq!(c.accepted, c.steps);
    assert_eq!(
        (c.no_object, c.object_stale, c.controller_errors, c.foreign),
        (0, 0, 0, 0)
    );
}

#[test]
fn no_loop_behind_the_address_is_a_clear_error() {
    let scenario =
        Scenario::load("trident", &[("duration".into(), toml::Value::Float(2.0))]).unwrap();
    let mut sim = Simulation::new(scenario).unwrap();
    // a port nothing listens on
    let remote = Remote::connect(
        "127.0.0.1:0".parse().unwrap(),
        "127.0.0.1:9".parse().unwrap(),
        Duration::from_millis(200),
    )
    .unwrap();
    sim.drive_remotely(remote);
    let Err((e, partial)) = sim.run(None, &mut |_| {}) else {
        panic!("a run without its controller cannot succeed");
    };
    let message = e.to_string();
    assert!(message.contains("remote controller"), "{message}");
    assert!(message.contains("tpik-rt"), "{message}");
    // the samples before the first vision estimate, the first controller step's failed
    assert!(matches!(e, tpik_sim::SimError::Remote { time, .. } if (time - 0.1).abs() < 1e-9));
    assert!(partial.samples.iter().all(|s| s.time < 0.1 + 1e-9));
}

/// A `tpik-rt --agent` loop in a thread: its stack written where it can read it.
fn agent_loop(
    sim: &tpik_sim::cooperative::CooperativeSimulation,
    k: usize,
    peer: std::net::SocketAddr,
    relay: std::net::SocketAddr,
    stop: &Arc<AtomicBool>,
    dir: &std::path::Path,
) -> (
    std::net::SocketAddr,
    std::thread::JoinHandle<tpik_rt::Report>,
) {
    let stack = dir.join(format!("agent{k}.toml"));
    std::fs::write(&stack, sim.agent_stack(k).unwrap()).unwrap();
    let any = "127.0.0.1:0".parse().unwrap();
    let config = Config {
        model: workspace().join("urdf/trident.urdf"),
        stack,
        rate: 1000.0,
        bind: any,
        peer,
        report_every: None,
        cooperation: Some(tpik_rt::CoopConfig::new(k as u8, any, relay).unwrap()),
        ..Config::default()
    };
    let flag = stop.clone();
    let (tx, rx) = std::sync::mpsc::channel();
    let thread = std::thread::spawn(move || {
        let mut rt = Runtime::new(config).expect("the loop starts");
        tx.send(rt.local_addr().unwrap()).unwrap();
        rt.run(&flag, &mut |_| {})
    });
    (rx.recv_timeout(Duration::from_secs(30)).unwrap(), thread)
}

#[test]
fn cooperative_transport_with_each_agent_in_its_own_tpik_rt_loop() {
    use tpik_sim::cooperative::CooperativeSimulation;
    use tpik_sim::remote::Relay;
    // the first 20 s: the hold's ramp, the link's losses and reorderings, the carry under way
    let scenario = Scenario::load(
        "cooperative_transport",
        &[("duration".into(), toml::Value::Float(20.0))],
    )
    .unwrap();
    let local = CooperativeSimulation::new(scenario.clone())
        .unwrap()
        .run(None)
        .unwrap_or_else(|(e, _)| panic!("{e}"));

    let mut sim = CooperativeSimulation::new(scenario).unwrap();
    let relay = Relay::bind("127.0.0.1:0".parse().unwrap()).unwrap();
    let relay_addr = relay.local_addr().unwrap();
    let dir = std::env::temp_dir().join(format!("tpik-hil-coop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let mut clients = Vec::new();
    let mut threads = Vec::new();
    for k in 0..2 {
        let client = Client::bind(
            "127.0.0.1:0".parse().unwrap(),
            "127.0.0.1:9".parse().unwrap(),
        )
        .unwrap();
        let (server, thread) = agent_loop(
            &sim,
            k,
            client.local_addr().unwrap(),
            relay_addr,
            &stop,
            &dir,
        );
        let mut client = client;
        client.set_server(server);
        clients.push(Remote::from_client(client, Duration::from_secs(10)));
        threads.push(thread);
    }
    let agents: [Remote; 2] = clients.try_into().ok().unwrap();
    sim.drive_remotely(agents, relay);
    let r = sim.run(None);
    stop.store(true, Ordering::Relaxed);
    let reports: Vec<tpik_rt::Report> = threads.into_iter().map(|t| t.join().unwrap()).collect();
    std::fs::remove_dir_all(&dir).ok();
    let remote = r.unwrap_or_else(|(e, _)| panic!("{e}"));

    // a self-comparison (the same controllers and policy in and out of process): the states
    // and the messages reach the loops bit for bit, the relay gives the link the messages in
    // the in-process order, so the runs agree to the bit (measured 2026-12-21: 0)
    assert_eq!(remote.samples.len(), local.samples.len());
    let mut worst = 0.0f64;
    for (r, l) in remote.samples.iter().zip(&local.samples) {
        for (ra, la) in r.agents.iter().zip(&l.agents) {
            for (x, y) in ra.y.iter().zip(&la.y) {
                worst = worst.max((x - y).abs());
            }
        }
    }
    let (last_r, last_l) = (remote.last().unwrap(), local.last().unwrap());
    println!(
        "two tpik-rt agents: y differs from the in-process run's by {worst:.2e} at most; the \
         pipe {:.4} m from its goal at 20 s (in process {:.4} m); link {:?} (in process {:?})",
        last_r.position_error, last_l.position_error, remote.link, local.link
    );
    assert_eq!(
        worst, 0.0,
        "the remote agents depart from the in-process ones"
    );
    assert_eq!(remote.link, local.link);
    for (k, report) in reports.iter().enumerate() {
        let c = &report.counters;
        println!(
            "agent {k}: {} steps, sent {}, received {}, late {}, holding {} steps, {:?} allocations",
            c.steps, c.coop_sent, c.coop_received, c.coop_late, c.coop_holding, report.allocations
        );
        // one message per 0.1 s of the run, every answer computed, nothing foreign or bad
        assert_eq!(c.steps as usize, remote.samples.len());
        assert_eq!(c.coop_sent as usize, remote.samples.len().div_ceil(10));
        assert_eq!(
            (c.coop_rejected, c.coop_foreign, c.controller_errors),
            (0, 0, 0)
        );
        assert_eq!(report.allocations, Some(0), "agent {k}'s loop allocated");
    }
    // what the link delivered reached the agents (kept, or older than the one kept)
    let got: u64 = reports
        .iter()
        .map(|r| r.counters.coop_received + r.counters.coop_late)
        .sum();
    assert_eq!(got, remote.link.delivered);
}
