//! What the loop reports: timing, counters, memory. Written as one human-readable line and
//! one JSON line, into any `io::Write`, without allocating (`write!` into a fixed buffer
//! by [`Report::json_line`] and [`Report::human_line`]), by a thread of its own
//! ([`Printer`]) so that printing never stalls the loop.

use std::io::{self, Cursor, Write};

use crate::histogram::Stats;
use crate::protocol::Reason;
use crate::sys::Rss;

/// Counts of everything the loop saw and did, since it started.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Datagrams read from the socket, from anyone.
    pub datagrams: u64,
    /// States accepted (from the peer, valid, newer than the last).
    pub accepted: u64,
    /// Datagrams from any address but the peer's, ignored.
    pub foreign: u64,
    /// Rejected: not a state of this protocol (magic, flags, reserved bytes, length, joint
    /// count, non-unit quaternion).
    pub malformed: u64,
    /// Rejected: shorter than it must be.
    pub truncated: u64,
    /// Rejected: another protocol version.
    pub wrong_version: u64,
    /// Rejected: NaN or infinity.
    pub non_finite: u64,
    /// Rejected: the same sequence number as the last accepted (a replay or a duplicate).
    pub replayed: u64,
    /// Rejected: a sequence number below the last accepted.
    pub out_of_order: u64,
    /// Rejected: a state of another session while the current one was live, or of a
    /// session the loop has left.
    pub session: u64,
    /// Sessions the peer started (the first one included): states of a new session
    /// accepted.
    pub sessions: u64,
    /// Accepted states saying the object has not been seen.
    pub no_object: u64,
    /// Times the object's pose was found too old (at a state, or while holding one).
    pub object_stale: u64,
    /// Times the state went stale (no valid state within the timeout).
    pub stale: u64,
    /// Controller steps that returned an error.
    pub controller_errors: u64,
    /// Controller steps run.
    pub steps: u64,
    /// Commands sent.
    pub commands: u64,
    /// Commands that were unsafe (zero), by [`Reason`] code.
    pub unsafe_by_reason: [u64; Reason::ALL.len()],
    /// Failed sends.
    pub send_errors: u64,
    /// Failed receives (other than "nothing pending").
    pub recv_errors: u64,
    /// Cycles that ended after their deadline.
    pub overruns: u64,
    /// Ticks skipped because a cycle ended more than a period late.
    pub skipped: u64,
    /// Cooperating (`--agent`): coordination messages sent to the peer.
    pub coop_sent: u64,
    /// Coordination messages from the peer kept (valid, newer than the last).
    pub coop_received: u64,
    /// Valid ones not newer than the one kept (late or duplicated), ignored.
    pub coop_late: u64,
    /// Rejected ones: not a coordination message of this protocol, out of range, or this
    /// agent's own number.
    pub coop_rejected: u64,
    /// Datagrams on the coordination socket from any address but the peer's, ignored.
    pub coop_foreign: u64,
    /// Steps taken holding or ramping (the hold factor below 1: the peer not heard, or
    /// not hearing this agent).
    pub coop_holding: u64,
}

impl Counters {
    /// States rejected, for any reason (foreign datagrams excluded).
    pub fn rejected(&self) -> u64 {
        self.malformed
            + self.truncated
            + self.wrong_version
            + self.non_finite
            + self.replayed
            + self.out_of_order
            + self.session
    }

    /// Unsafe commands sent, any reason.
    pub fn unsafe_commands(&self) -> u64 {
        self.unsafe_by_reason.iter().sum()
    }

    /// Every count but the unsafe commands by reason, named as the JSON report names it.
    pub fn fields(&self) -> [(&'static str, u64); 27] {
        [
            ("datagrams", self.datagrams),
            ("accepted", self.accepted),
            ("foreign", self.foreign),
            ("malformed", self.malformed),
            ("truncated", self.truncated),
            ("wrong_version", self.wrong_version),
            ("non_finite", self.non_finite),
            ("replayed", self.replayed),
            ("out_of_order", self.out_of_order),
            ("session", self.session),
            ("sessions", self.sessions),
            ("no_object", self.no_object),
            ("object_stale", self.object_stale),
            ("stale", self.stale),
            ("controller_errors", self.controller_errors),
            ("steps", self.steps),
            ("commands", self.commands),
            ("send_errors", self.send_errors),
            ("recv_errors", self.recv_errors),
            ("overruns", self.overruns),
            ("skipped", self.skipped),
            ("coop_sent", self.coop_sent),
            ("coop_received", self.coop_received),
            ("coop_late", self.coop_late),
            ("coop_rejected", self.coop_rejected),
            ("coop_foreign", self.coop_foreign),
            ("coop_holding", self.coop_holding),
        ]
    }
}

/// Whether a report is periodic or the last one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Covers the cycles since the previous report.
    Interval,
    /// Covers the whole run (sent once, when the loop stops).
    Summary,
}

/// One report: the window's timing, the run's counters, the memory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report {
    /// Interval or summary.
    pub kind: Kind,
    /// Seconds since the loop started.
    pub elapsed: f64,
    /// The loop's rate (Hz).
    pub rate: f64,
    /// Cycles run since the start.
    pub cycles: u64,
    /// From the tick to the end of the cycle's work (ns), over the window: a cycle
    /// overruns when this exceeds the period.
    pub cycle: Stats,
    /// From the tick to the wake-up (ns): the scheduling latency.
    pub wake: Stats,
    /// The controller's step alone (ns).
    pub compute: Stats,
    /// Overruns in the window.
    pub overruns: u64,
    /// Ticks skipped in the window.
    pub skipped: u64,
    /// Everything counted since the start.
    pub counters: Counters,
    /// Resident memory when the loop started (after start-up).
    pub rss_start: Rss,
    /// Resident memory now.
    pub rss: Rss,
    /// Allocations by the loop's thread since the loop started (`None` without the
    /// counting allocator).
    pub allocations: Option<u64>,
    /// Allocations by the whole process since the loop started.
    pub process_allocations: Option<u64>,
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

fn kb(bytes: u64) -> u64 {
    bytes / 1024
}

fn write_stats(w: &mut impl Write, name: &str, s: &Stats) -> io::Result<()> {
    write!(
        w,
        "\"{name}\":{{\"count\":{},\"p50\":{:.3},\"p99\":{:.3},\"p999\":{:.3},\"max\":{:.3},\"mean\":{:.3}}}",
        s.count,
        us(s.p50),
        us(s.p99),
        us(s.p999),
        us(s.max),
        s.mean / 1000.0
    )
}

fn write_option(w: &mut impl Write, v: Option<u64>) -> io::Result<()> {
    match v {
        Some(v) => write!(w, "{v}"),
        None => w.write_all(b"null"),
    }
}

impl Report {
    /// The report as one JSON object on one line (times in µs, memory in KiB), with its
    /// newline.
    pub fn write_json(&self, w: &mut impl Write) -> io::Result<()> {
        let c = &self.counters;
        let kind = match self.kind {
            Kind::Interval => "interval",
            Kind::Summary => "summary",
        };
        write!(
            w,
            "{{\"tpik_rt\":\"{kind}\",\"elapsed_s\":{:.3},\"rate_hz\":{},\"cycles\":{},",
            self.elapsed, self.rate, self.cycles
        )?;
        write_stats(w, "cycle_us", &self.cycle)?;
        w.write_all(b",")?;
        write_stats(w, "wake_us", &self.wake)?;
        w.write_all(b",")?;
        write_stats(w, "compute_us", &self.compute)?;
        write!(
            w,
            ",\"overruns\":{},\"skipped\":{},\"counters\":{{",
            self.overruns, self.skipped
        )?;
        for (i, (name, value)) in c.fields().iter().enumerate() {
            let comma = if i > 0 { "," } else { "" };
            write!(w, "{comma}\"{name}\":{value}")?;
        }
        w.write_all(b"},\"unsafe\":{")?;
        for (i, r) in Reason::ALL.iter().enumerate().skip(1) {
            if i > 1 {
                w.write_all(b",")?;
            }
            write!(w, "\"{}\":{}", r.name(), c.unsafe_by_reason[i])?;
        }
        write!(
            w,
            "}},\"rss_kib\":{{\"start\":{},\"now\":{},\"anonymous_start\":{},\"anonymous_now\":{}}},\
             \"allocations\":",
            kb(self.rss_start.resident),
            kb(self.rss.resident),
            kb(self.rss_start.anonymous),
            kb(self.rss.anonymous),
        )?;
        write_option(w, self.allocations)?;
        w.write_all(b",\"process_allocations\":")?;
        write_option(w, self.process_allocations)?;
        w.write_all(b"}\n")
    }

    /// The report as one human-readable line, with its newline.
    pub fn write_human(&self, w: &mut impl Write) -> io::Result<()> {
        let c = &self.counters;
        let label = match self.kind {
            Kind::Interval => "interval",
            Kind::Summary => "summary ",
        };
        write!(
            w,
            "tpik-rt {label} {:8.1} s {:9} cycles | cycle p50 {:.1} p99 {:.1} max {:.1} µs | \
             wake p99 {:.1} µs | step p50 {:.1} p99 {:.1} µs | overruns {} skipped {} | \
             states {} accepted {} rejected {} foreign, sessions {} | unsafe {}",
            self.elapsed,
            self.cycles,
            us(self.cycle.p50),
            us(self.cycle.p99),
            us(self.cycle.max),
            us(self.wake.p99),
            us(self.compute.p50),
            us(self.compute.p99),
            self.overruns,
            self.skipped,
            c.accepted,
            c.rejected(),
            c.foreign,
            c.sessions,
            c.unsafe_commands(),
        )?;
        let mut first = true;
        for (i, r) in Reason::ALL.iter().enumerate().skip(1) {
            if c.unsafe_by_reason[i] > 0 {
                write!(
                    w,
                    "{}{} {}",
                    if first { " (" } else { ", " },
                    r.name(),
                    c.unsafe_by_reason[i]
                )?;
                first = false;
            }
        }
        if !first {
            w.write_all(b")")?;
        }
        if c.coop_sent > 0 || c.coop_received > 0 {
            write!(
                w,
                " | peer: sent {} received {} late {} rejected {} foreign {}, holding {} steps",
                c.coop_sent,
                c.coop_received,
                c.coop_late,
                c.coop_rejected,
                c.coop_foreign,
                c.coop_holding
            )?;
        }
        write!(
            w,
            " | rss {} KiB (anonymous {} KiB, {:+} since start) | allocations ",
            kb(self.rss.resident),
            kb(self.rss.anonymous),
            kb(self.rss.anonymous) as i64 - kb(self.rss_start.anonymous) as i64,
        )?;
        write_option(w, self.allocations)?;
        w.write_all(b"\n")
    }

    /// [`Self::write_json`] into `buf`; returns the bytes written (a too-small buffer
    /// gives a cut line).
    pub fn json_line<'a>(&self, buf: &'a mut [u8]) -> &'a [u8] {
        let mut c = Cursor::new(&mut buf[..]);
        let _ = self.write_json(&mut c);
        let n = c.position() as usize;
        &buf[..n]
    }

    /// [`Self::write_human`] into `buf`; returns the bytes written.
    pub fn human_line<'a>(&self, buf: &'a mut [u8]) -> &'a [u8] {
        let mut c = Cursor::new(&mut buf[..]);
        let _ = self.write_human(&mut c);
        let n = c.position() as usize;
        &buf[..n]
    }
}

#[derive(Default)]
struct Slot {
    report: Option<Report>,
    started: bool,
    done: bool,
}

/// Prints reports from a thread of its own, so that a slow terminal or a full pipe never
/// stalls the loop: [`Printer::offer`] hands a report over only if the slot is free at
/// once (a report not printed yet is replaced; one offered while the printer takes the
/// previous is dropped). Allocates nothing after [`Printer::spawn`].
pub struct Printer {
    slot: std::sync::Arc<(std::sync::Mutex<Slot>, std::sync::Condvar)>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Printer {
    /// Starts the thread that calls `print` on each report handed over; returns once the
    /// thread has started and touched stdout and stderr (their first use allocates).
    pub fn spawn(mut print: impl FnMut(&Report) + Send + 'static) -> io::Result<Self> {
        let slot = std::sync::Arc::new((
            std::sync::Mutex::new(Slot::default()),
            std::sync::Condvar::new(),
        ));
        let theirs = slot.clone();
        let thread = std::thread::Builder::new()
            .name("tpik-rt reports".into())
            .spawn(move || {
                let (lock, ready) = &*theirs;
                let _ = io::stderr().write_all(b"");
                let _ = io::stdout().lock().flush();
                let Ok(mut s) = lock.lock() else { return };
                s.started = true;
                ready.notify_all();
                loop {
                    if let Some(r) = s.report.take() {
                        drop(s);
                        print(&r); // the slot is free meanwhile
                        s = match lock.lock() {
                            Ok(s) => s,
                            Err(_) => return,
                        };
                    } else if s.done {
                        return;
                    } else {
                        s = match ready.wait(s) {
                            Ok(s) => s,
                            Err(_) => return,
                        };
                    }
                }
            })?;
        {
            let (lock, ready) = &*slot;
            let mut s = lock
                .lock()
                .map_err(|_| io::Error::other("report printer"))?;
            while !s.started {
                s = ready
                    .wait(s)
                    .map_err(|_| io::Error::other("report printer"))?;
            }
        }
        Ok(Self {
            slot,
            thread: Some(thread),
        })
    }

    /// Hands `report` over without waiting.
    pub fn offer(&self, report: &Report) {
        let (lock, ready) = &*self.slot;
        if let Ok(mut s) = lock.try_lock() {
            s.report = Some(*report);
            ready.notify_one();
        }
    }

    /// Lets the thread print what it holds, then stops it.
    pub fn finish(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        let (lock, ready) = &*self.slot;
        if let Ok(mut s) = lock.lock() {
            s.done = true;
            ready.notify_all();
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Printer {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Writes a report as the binary does: the text line to stderr, the JSON line to stdout.
pub fn print_stdio(r: &Report) {
    let mut buf = [0u8; 4096];
    let _ = io::stderr().write_all(r.human_line(&mut buf));
    let mut out = io::stdout().lock();
    let _ = out.write_all(r.json_line(&mut buf));
    let _ = out.flush();
}
