//! The operating system around the loop (Linux): stop signals, resident memory, real-time
//! scheduling, timer slack. Nothing here allocates once set up.

use std::fs::File;
use std::io;
use std::os::unix::fs::FileExt;
use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    // async-signal-safe: one atomic store
    STOP.store(true, Ordering::SeqCst);
}

/// Makes SIGINT and SIGTERM set the returned flag (the loop stops at its next cycle and
/// reports) instead of killing the process.
pub fn stop_on_signals() -> io::Result<&'static AtomicBool> {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction is valid; the handler only stores an atomic.
        let mut action: libc::sigaction = unsafe { std::mem::zeroed() };
        action.sa_sigaction = on_signal as *const () as libc::sighandler_t;
        action.sa_flags = libc::SA_RESTART;
        // SAFETY: `action` is initialized; a null old action is allowed.
        let r = unsafe { libc::sigaction(sig, &action, std::ptr::null_mut()) };
        if r != 0 {
            return Err(io::Error::last_os_error());
        }
    }
    Ok(&STOP)
}

/// Resident memory from `/proc/self/statm`, opened once and re-read without allocating.
pub struct Memory {
    file: File,
    page: u64,
}

/// Resident set size, in bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Rss {
    /// All resident pages (`statm` field 2).
    pub resident: u64,
    /// Resident anonymous memory: heap, stacks (resident − shared, fields 2 − 3).
    pub anonymous: u64,
}

impl Memory {
    /// Opens `/proc/self/statm`.
    pub fn open() -> io::Result<Self> {
        // SAFETY: sysconf has no preconditions.
        let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
        Ok(Self {
            file: File::open("/proc/self/statm")?,
            page: if page > 0 { page as u64 } else { 4096 },
        })
    }

    /// The current resident set (zeros if the file cannot be read).
    pub fn rss(&self) -> Rss {
        let mut buf = [0u8; 256];
        let n = self.file.read_at(&mut buf, 0).unwrap_or(0);
        let mut fields = buf[..n]
            .split(|b| b.is_ascii_whitespace())
            .filter(|f| !f.is_empty())
            .map(|f| {
                f.iter()
                    .try_fold(0u64, |a, &d| {
                        d.is_ascii_digit().then(|| a * 10 + u64::from(d - b'0'))
                    })
                    .unwrap_or(0)
            });
        let _size = fields.next();
        let resident = fields.next().unwrap_or(0);
        let shared = fields.next().unwrap_or(0);
        Rss {
            resident: resident * self.page,
            anonymous: resident.saturating_sub(shared) * self.page,
        }
    }
}

/// Sets the calling thread's timer slack to 1 ns (the default 50 µs would make every
/// sleep up to 50 µs late).
pub fn tight_timer_slack() {
    // SAFETY: PR_SET_TIMERSLACK takes an unsigned long; no memory is passed.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0);
    }
}

/// Runs the calling thread under SCHED_FIFO at `priority` (1-99) and locks every page of
/// the process in memory (now and later): no page fault, no preemption by ordinary work.
/// Needs CAP_SYS_NICE and CAP_IPC_LOCK (or root, or a suitable rlimit). Threads the
/// calling thread spawns afterwards inherit SCHED_FIFO: spawn the others first.
pub fn realtime(priority: i32) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is initialized; 0 is the calling thread.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        return Err(io::Error::other(format!(
            "SCHED_FIFO priority {priority}: {}",
            io::Error::last_os_error()
        )));
    }
    // SAFETY: mlockall takes flags only.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        return Err(io::Error::other(format!(
            "mlockall: {}",
            io::Error::last_os_error()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_statm() {
        let m = Memory::open().unwrap();
        let r = m.rss();
        assert!(r.resident > 0 && r.anonymous > 0 && r.anonymous <= r.resident);
        // a second read of the same file gives a value again
        assert!(m.rss().resident > 0);
    }
}
