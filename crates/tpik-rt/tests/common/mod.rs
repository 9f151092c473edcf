//! The loop in a thread on loopback with ephemeral ports, and a client that is its peer.

#![allow(dead_code)]

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tpik_rt::plant::Kinematic;
use tpik_rt::protocol::{Command, Reason, State};
use tpik_rt::{Client, Config, CoopConfig, Report, Runtime, alloc};

pub fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The shipped TRIDENT model and stack, the loop and its peer on loopback, ephemeral ports.
pub fn config(rate: f64) -> Config {
    Config {
        model: workspace().join("urdf/trident.urdf"),
        stack: workspace().join("config/trident.toml"),
        rate,
        bind: "127.0.0.1:0".parse().unwrap(),
        peer: "127.0.0.1:9".parse().unwrap(), // replaced by the client's
        report_every: None,
        ..Config::default()
    }
}

/// The loop as agent `agent` of `config/trident_coop.toml` (200 Hz), its coordination
/// messages to and from `peer`, its own socket on an ephemeral port.
pub fn agent_config(agent: u8, peer: SocketAddr) -> Config {
    let mut c = config(200.0);
    c.stack = workspace().join("config/trident_coop.toml");
    c.cooperation = Some(CoopConfig::new(agent, "127.0.0.1:0".parse().unwrap(), peer).unwrap());
    c
}

/// What the loop thread gives back.
pub struct Finished {
    pub summary: Report,
    pub reports: Vec<Report>,
    /// Allocations of the loop thread during `run`, counted outside it.
    pub thread_allocations: u64,
}

pub struct Harness {
    pub client: Client,
    pub server: SocketAddr,
    /// The coordination socket's address, when the loop cooperates.
    pub coop: Option<SocketAddr>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Finished>>,
}

impl Harness {
    /// Binds the client, starts the loop with it as the peer.
    pub fn start(config: Config) -> Self {
        Self::start_routed(config, None, |_, server| server)
    }

    /// Binds the client, starts the loop with `peer` as its peer (the client's address when
    /// `None`), and points the client at `route(client, loop)`: for a link between the two
    /// that is each end's peer.
    pub fn start_routed(
        mut config: Config,
        peer: Option<SocketAddr>,
        route: impl FnOnce(SocketAddr, SocketAddr) -> SocketAddr,
    ) -> Self {
        let mut client = Client::bind(
            "127.0.0.1:0".parse().unwrap(),
            "127.0.0.1:9".parse().unwrap(),
        )
        .unwrap();
        config.peer = peer.unwrap_or(client.local_addr().unwrap());
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = std::sync::mpsc::channel();
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut rt = Runtime::new(config).expect("the loop starts");
            tx.send((rt.local_addr().unwrap(), rt.coop_addr().map(Result::unwrap)))
                .unwrap();
            // room for the periodic reports, reserved before the loop (no heap in it)
            let mut reports = Vec::with_capacity(1024);
            let before = alloc::thread();
            let summary = rt.run(&flag, &mut |r: &Report| {
                if reports.len() < reports.capacity() {
                    reports.push(*r);
                }
            });
            let thread_allocations = alloc::thread() - before;
            Finished {
                summary,
                reports,
                thread_allocations,
            }
        });
        let (server, coop) = rx.recv_timeout(Duration::from_secs(30)).unwrap();
        let server = route(client.local_addr().unwrap(), server);
        client.set_server(server);
        Self {
            client,
            server,
            coop,
            stop,
            thread: Some(thread),
        }
    }

    /// Stops the loop and gives its summary.
    pub fn finish(mut self) -> Finished {
        self.stop_loop()
    }

    /// Stops the loop and gives its summary, the client kept (to read what is left).
    pub fn stop_loop(&mut self) -> Finished {
        self.stop.store(true, Ordering::SeqCst);
        self.thread.take().expect("the loop runs").join().unwrap()
    }

    /// Waits (at most `timeout`) for a command satisfying `f`.
    pub fn wait_for(&mut self, timeout: Duration, f: impl Fn(&Command) -> bool) -> Command {
        let until = Instant::now() + timeout;
        let mut last = None;
        while Instant::now() < until {
            if let Some(c) = self.client.recv(Duration::from_millis(50)).unwrap() {
                if f(&c) {
                    return c;
                }
                last = Some(c);
            }
        }
        panic!("no such command within {timeout:?}; the last was {last:?}");
    }

    /// Waits for a command with `reason`.
    pub fn wait_reason(&mut self, reason: Reason) -> Command {
        self.wait_for(Duration::from_secs(5), |c| c.reason == reason)
    }

    /// Sends raw bytes from the peer's socket.
    pub fn send_raw(&self, bytes: &[u8]) {
        self.client.socket().send_to(bytes, self.server).unwrap();
    }

    /// `s` in the client's session, as [`Client::send`] would send it (for raw bytes).
    pub fn stamped(&self, mut s: State) -> State {
        s.session = self.client.session().get();
        s
    }

    /// The robot's process restarts: its socket closed, a new one bound to the same
    /// address (the loop's peer), in a new session.
    pub fn restart_client(&mut self) {
        let addr = self.client.local_addr().unwrap();
        let placeholder = Client::bind("127.0.0.1:0".parse().unwrap(), self.server).unwrap();
        drop(std::mem::replace(&mut self.client, placeholder));
        let old = self.client.session();
        self.client = Client::bind(addr, self.server).unwrap();
        while self.client.session() == old {
            self.client.new_session();
        }
    }
}

impl Drop for Harness {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A valid TRIDENT state with the object seen just now, in session 1 (a client sends it in
/// its own).
pub fn state(sequence: u64) -> State {
    let mut k = Kinematic::trident();
    let mut s = k.state(sequence);
    s.session = 1;
    s
}

/// A state at `t` (s) with the object seen at `t`.
pub fn at(seq: u64, t: f64) -> State {
    let mut s = state(seq);
    s.timestamp = t;
    if let Some(o) = s.object.as_mut() {
        o.timestamp = t;
    }
    s
}
