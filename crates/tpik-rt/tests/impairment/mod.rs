//! A faulty network between two UDP endpoints, in user space: what Linux's netem does to a
//! link (loss, delay, jitter, duplication, reordering, corruption), drawn from a seed, and a
//! record of what it did to every datagram, so that a test can say exactly what the
//! receivers must have counted instead of "within netem's randomness".
//!
//! Why not netem itself: the kernels these tests run on may lack `sch_netem` (`tc qdisc add
//! … netem` answers "Specified qdisc kind is unknown" on this project's CI machines, and
//! loading modules is not allowed there), and netem's choices cannot be read back.
//!
//! A [`Link`] has two sockets, one facing each end (`a`, `b`): an end sends to the socket
//! facing it and receives from it, so to each end the link is its peer. Each direction runs
//! in a thread of its own with its own [`Faults`] (changeable while it runs) and its own
//! random stream.
//!
//! Corruption flips one bit of the first six bytes (the magic and the version, which every
//! message of the protocol carries): the protocol has no checksum of its own and leaves the
//! rest of a datagram's integrity to UDP's, so a flip elsewhere could only be caught by the
//! kernel (and Linux does not check checksums on loopback).

#![allow(dead_code)]

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What a direction of the link does to each datagram, drawn independently per datagram.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Faults {
    /// Probability that a datagram is dropped.
    pub loss: f64,
    /// Probability that a datagram that is not dropped is sent twice (the copy with its own
    /// delay, as netem's).
    pub duplicate: f64,
    /// Probability that a datagram is corrupted (one bit of its magic or version flipped).
    pub corrupt: f64,
    /// Delay of every datagram.
    pub delay: Duration,
    /// Half-width of a uniform spread around the delay (datagrams overtake each other when
    /// it exceeds their spacing).
    pub jitter: Duration,
    /// Probability that a datagram skips the delay (netem's `reorder`: it overtakes the
    /// delayed ones before it).
    pub reorder: f64,
}

impl Faults {
    /// A perfect link.
    pub const NONE: Self = Self {
        loss: 0.0,
        duplicate: 0.0,
        corrupt: 0.0,
        delay: Duration::ZERO,
        jitter: Duration::ZERO,
        reorder: 0.0,
    };
    /// A link that delivers nothing.
    pub const CUT: Self = Self {
        loss: 1.0,
        ..Self::NONE
    };
}

/// What became of one datagram that left the link, in the order it left.
#[derive(Clone, Debug, PartialEq)]
pub struct Delivered {
    /// Its index among the datagrams the link received in this direction (from 0).
    pub index: usize,
    /// The bit flipped (0-47, bit `k % 8` of byte `k / 8`), if it was corrupted.
    pub flipped: Option<usize>,
    /// The bytes delivered.
    pub bytes: Vec<u8>,
}

/// One direction's record.
#[derive(Clone, Debug, Default)]
pub struct Record {
    /// Datagrams received from the sending end.
    pub received: usize,
    /// Of them, dropped.
    pub lost: usize,
    /// Of them, sent twice.
    pub duplicated: usize,
    /// Copies corrupted (a duplicate's copies each drawn).
    pub corrupted: usize,
    /// Copies sent without the delay.
    pub reordered: usize,
    /// Every copy delivered, in the order it was sent to the receiving end.
    pub delivered: Vec<Delivered>,
    /// Copies waiting for their time.
    pub in_flight: usize,
}

struct Direction {
    faults: Mutex<Faults>,
    record: Mutex<Record>,
}

/// A small, seeded generator (SplitMix64): the link's choices are the seed's.
struct Draws(u64);

impl Draws {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && self.uniform() < p
    }
}

/// A copy waiting to leave: at `at`, in the order it was queued among equal times.
#[derive(PartialEq, Eq, PartialOrd, Ord)]
struct Pending {
    at: Instant,
    order: u64,
    index: usize,
    flipped: Option<usize>,
    bytes: Vec<u8>,
}

/// The link: bound at [`Link::bind`], forwarding from [`Link::start`].
pub struct Link {
    a: UdpSocket,
    b: UdpSocket,
    ab: Arc<Direction>,
    ba: Arc<Direction>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl Link {
    /// Binds the two sockets on loopback (ephemeral ports); nothing is forwarded yet.
    pub fn bind() -> Self {
        let socket = || UdpSocket::bind("127.0.0.1:0").expect("a loopback socket");
        let direction = || {
            Arc::new(Direction {
                faults: Mutex::new(Faults::NONE),
                record: Mutex::new(Record::default()),
            })
        };
        Self {
            a: socket(),
            b: socket(),
            ab: direction(),
            ba: direction(),
            stop: Arc::new(AtomicBool::new(false)),
            threads: Vec::new(),
        }
    }

    /// The address end `a` sends to (and hears from).
    pub fn facing_a(&self) -> SocketAddr {
        self.a.local_addr().unwrap()
    }

    /// The address end `b` sends to (and hears from).
    pub fn facing_b(&self) -> SocketAddr {
        self.b.local_addr().unwrap()
    }

    /// Forwards `a → b` and `b → a` from now on, each direction's draws from `seed`. Only
    /// datagrams from `a` (from `b`) are taken on `a`'s (`b`'s) side; others are ignored.
    pub fn start(&mut self, a: SocketAddr, b: SocketAddr, seed: u64) {
        let clone = |s: &UdpSocket| s.try_clone().unwrap();
        let plan = [
            (clone(&self.a), clone(&self.b), a, b, self.ab.clone(), seed),
            (clone(&self.b), clone(&self.a), b, a, self.ba.clone(), !seed),
        ];
        for (rx, tx, from, to, d, seed) in plan {
            let stop = self.stop.clone();
            self.threads.push(std::thread::spawn(move || {
                forward(&rx, &tx, from, to, &d, Draws(seed), &stop);
            }));
        }
    }

    /// Sets the faults of `a → b`.
    pub fn set_ab(&self, f: Faults) {
        *self.ab.faults.lock().unwrap() = f;
    }

    /// Sets the faults of `b → a`.
    pub fn set_ba(&self, f: Faults) {
        *self.ba.faults.lock().unwrap() = f;
    }

    /// Sets both directions' faults.
    pub fn set(&self, f: Faults) {
        self.set_ab(f);
        self.set_ba(f);
    }

    /// What `a → b` did so far.
    pub fn ab(&self) -> Record {
        self.ab.record.lock().unwrap().clone()
    }

    /// What `b → a` did so far.
    pub fn ba(&self) -> Record {
        self.ba.record.lock().unwrap().clone()
    }

    /// Waits until `a → b` has received `n` datagrams and delivered every copy it keeps
    /// (at most `bound`, which only catches a hang).
    pub fn settle_ab(&self, n: usize, bound: Duration) -> Record {
        settle(&self.ab, n, bound)
    }

    /// The same for `b → a`.
    pub fn settle_ba(&self, n: usize, bound: Duration) -> Record {
        settle(&self.ba, n, bound)
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

fn settle(d: &Direction, n: usize, bound: Duration) -> Record {
    let until = Instant::now() + bound;
    loop {
        let r = d.record.lock().unwrap().clone();
        if r.received >= n && r.in_flight == 0 {
            return r;
        }
        assert!(
            Instant::now() < until,
            "the link did not settle within {bound:?}: {} of {n} received, {} in flight",
            r.received,
            r.in_flight
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// One direction: datagrams from `from` on `rx` queued with their fates, released on `tx`
/// to `to` when their time comes.
fn forward(
    rx: &UdpSocket,
    tx: &UdpSocket,
    from: SocketAddr,
    to: SocketAddr,
    d: &Direction,
    mut draws: Draws,
    stop: &AtomicBool,
) {
    let mut queue: BinaryHeap<Reverse<Pending>> = BinaryHeap::with_capacity(4096);
    let mut order = 0u64;
    let mut buf = [0u8; 2048];
    while !stop.load(Ordering::SeqCst) {
        let now = Instant::now();
        while queue.peek().is_some_and(|Reverse(p)| p.at <= now) {
            let Reverse(p) = queue.pop().unwrap();
            let _ = tx.send_to(&p.bytes, to);
            let mut r = d.record.lock().unwrap();
            r.in_flight -= 1;
            r.delivered.push(Delivered {
                index: p.index,
                flipped: p.flipped,
                bytes: p.bytes,
            });
        }
        let wait = queue
            .peek()
            .map_or(Duration::from_millis(5), |Reverse(p)| {
                p.at.saturating_duration_since(now)
            })
            .clamp(Duration::from_micros(50), Duration::from_millis(5));
        rx.set_read_timeout(Some(wait)).unwrap();
        let Ok((n, sender)) = rx.recv_from(&mut buf) else {
            continue;
        };
        if sender != from {
            continue;
        }
        let f = *d.faults.lock().unwrap();
        let mut r = d.record.lock().unwrap();
        let index = r.received;
        r.received += 1;
        if draws.chance(f.loss) {
            r.lost += 1;
            continue;
        }
        let copies = if draws.chance(f.duplicate) { 2 } else { 1 };
        if copies == 2 {
            r.duplicated += 1;
        }
        let arrived = Instant::now();
        for _ in 0..copies {
            let mut bytes = buf[..n].to_vec();
            let flipped = draws.chance(f.corrupt).then(|| {
                let bit = (draws.next() % 48) as usize;
                bytes[bit / 8] ^= 1 << (bit % 8);
                bit
            });
            r.corrupted += usize::from(flipped.is_some());
            let delay = if draws.chance(f.reorder) {
                r.reordered += 1;
                Duration::ZERO
            } else {
                let spread = f.jitter.as_secs_f64() * (2.0 * draws.uniform() - 1.0);
                Duration::from_secs_f64((f.delay.as_secs_f64() + spread).max(0.0))
            };
            queue.push(Reverse(Pending {
                at: arrived + delay,
                order,
                index,
                flipped,
                bytes,
            }));
            order += 1;
            r.in_flight += 1;
        }
    }
}
