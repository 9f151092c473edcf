//! A fresh controller for each new session, without the loop touching the heap: one is
//! built at start-up beside the loop's own; at a new session the loop swaps it in
//! ([`Spare::swap`]: a `try_lock` and two pointer moves) and hands the used one over to a
//! thread of its own, which drops it and builds the next spare. A new session thus starts
//! from a controller exactly as it was at start-up (no action chosen yet, no transition
//! under way), as if the loop had been restarted, while the loop's thread allocates
//! nothing. The only allocations after start-up are that thread's, one controller per new
//! session.

use std::io;
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

use tpik_core::dynamic::AnyController;

type Controller = Box<dyn AnyController>;

#[derive(Default)]
struct Slot {
    ready: Option<Controller>,
    used: Option<Controller>,
    started: bool,
    done: bool,
}

/// The spare controller and the thread that keeps one ready.
pub struct Spare {
    shared: Arc<(Mutex<Slot>, Condvar)>,
    thread: Option<JoinHandle<()>>,
}

impl Spare {
    /// Starts the thread with `first` ready; `build` makes each next one (`None`: it could
    /// not, and no spare is ready from then on). Returns once the thread waits.
    pub fn spawn(
        first: Controller,
        mut build: impl FnMut() -> Option<Controller> + Send + 'static,
    ) -> io::Result<Self> {
        let shared = Arc::new((
            Mutex::new(Slot {
                ready: Some(first),
                ..Slot::default()
            }),
            Condvar::new(),
        ));
        let theirs = shared.clone();
        let thread = std::thread::Builder::new()
            .name("tpik-rt spare".into())
            .spawn(move || {
                let (lock, wake) = &*theirs;
                let Ok(mut s) = lock.lock() else { return };
                s.started = true;
                wake.notify_all();
                let mut can_build = true;
                loop {
                    if s.done {
                        return;
                    }
                    if let Some(used) = s.used.take() {
                        drop(s);
                        drop(used);
                    } else if s.ready.is_none() && can_build {
                        drop(s);
                        let next = build();
                        can_build = next.is_some();
                        s = match lock.lock() {
                            Ok(s) => s,
                            Err(_) => return,
                        };
                        s.ready = next;
                        continue;
                    } else {
                        s = match wake.wait(s) {
                            Ok(s) => s,
                            Err(_) => return,
                        };
                        continue;
                    }
                    s = match lock.lock() {
                        Ok(s) => s,
                        Err(_) => return,
                    };
                }
            })?;
        {
            let (lock, wake) = &*shared;
            let mut s = lock.lock().map_err(|_| io::Error::other("spare"))?;
            while !s.started {
                s = wake.wait(s).map_err(|_| io::Error::other("spare"))?;
            }
        }
        Ok(Self {
            shared,
            thread: Some(thread),
        })
    }

    /// Puts the spare in `controller`'s place and hands the used one to the thread, if a
    /// spare is ready and the thread is not holding the slot at this instant; else leaves
    /// `controller` as it is and returns false. Never waits, never allocates.
    pub fn swap(&self, controller: &mut Controller) -> bool {
        let (lock, wake) = &*self.shared;
        let Ok(mut s) = lock.try_lock() else {
            return false;
        };
        if s.used.is_some() {
            return false;
        }
        let Some(fresh) = s.ready.take() else {
            return false;
        };
        s.used = Some(std::mem::replace(controller, fresh));
        wake.notify_one();
        true
    }
}

impl Drop for Spare {
    fn drop(&mut self) {
        let (lock, wake) = &*self.shared;
        if let Ok(mut s) = lock.lock() {
            s.done = true;
            wake.notify_all();
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
