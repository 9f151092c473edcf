//! The robot's side: a small blocking client of the loop (a simulator's hardware-in-the-loop
//! mode, a test, a bridge to a real vehicle). It encodes [`State`]s stamped with its
//! session (drawn at random when it binds: a restarted robot is a new session), decodes
//! [`Command`]s, ignores datagrams from anyone but the loop and commands of other sessions
//! that would move the robot, and never allocates once bound.

use std::fmt;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::num::NonZeroU32;
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use crate::protocol::{COMMAND_MAX, Command, State};

/// Why an exchange failed.
#[derive(Debug)]
pub enum ClientError {
    /// The socket.
    Io(io::Error),
    /// No command acknowledging the state arrived in time.
    Timeout {
        /// The state's sequence number.
        sequence: u64,
        /// How long it waited.
        waited: Duration,
    },
}

impl fmt::Display for ClientError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io(e) => write!(f, "{e}"),
            Self::Timeout { sequence, waited } => write!(
                f,
                "no command acknowledged state {sequence} within {:.1} ms",
                waited.as_secs_f64() * 1e3
            ),
        }
    }
}

impl std::error::Error for ClientError {}

impl From<io::Error> for ClientError {
    fn from(e: io::Error) -> Self {
        Self::Io(e)
    }
}

/// A UDP client of the loop.
pub struct Client {
    socket: UdpSocket,
    server: SocketAddr,
    session: NonZeroU32,
    rx: [u8; 2 * COMMAND_MAX],
    /// Datagrams ignored because they came from another address than the loop's.
    pub foreign: u64,
    /// Datagrams from the loop that were not valid commands.
    pub invalid: u64,
    /// Commands ignored because they would move the robot (reason `ok`) and belong to
    /// another session than this client's (the loop still following an earlier session).
    pub other_session: u64,
}

/// A session id drawn at random (the kernel's `getrandom`; the clock and the process id
/// should it fail): never 0, and two starts of a sender practically never draw the same.
pub fn random_session() -> NonZeroU32 {
    let mut b = [0u8; 4];
    // SAFETY: `b` is 4 writable bytes.
    let n = unsafe { libc::getrandom(b.as_mut_ptr().cast(), b.len(), 0) };
    let mut v = u32::from_le_bytes(b);
    if n != 4 {
        static DRAWS: AtomicU64 = AtomicU64::new(0);
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        // splitmix64 of the clock, the process and the draws so far
        let mut x =
            t ^ (u64::from(std::process::id()) << 32) ^ DRAWS.fetch_add(1, Ordering::Relaxed);
        x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        v = (x ^ (x >> 31)) as u32;
    }
    NonZeroU32::new(v).unwrap_or(NonZeroU32::MIN)
}

impl Client {
    /// Binds `local` (the loop's `--peer`) and talks to the loop at `server` (its
    /// `--bind`), in a new session ([`random_session`]).
    pub fn bind(local: SocketAddr, server: SocketAddr) -> io::Result<Self> {
        let socket = UdpSocket::bind(local)?;
        socket.set_nonblocking(true)?;
        Ok(Self {
            socket,
            server,
            session: random_session(),
            rx: [0; 2 * COMMAND_MAX],
            foreign: 0,
            invalid: 0,
            other_session: 0,
        })
    }

    /// The session its states carry.
    pub fn session(&self) -> NonZeroU32 {
        self.session
    }

    /// Sends its states in `session` from now on (a boot counter kept by the robot, say);
    /// number them from 1 again unless it is the same session.
    pub fn set_session(&mut self, session: NonZeroU32) {
        self.session = session;
    }

    /// Starts a new session (drawn at random) and returns it: the robot behind a
    /// long-running bridge restarted; number the states from 1 again.
    pub fn new_session(&mut self) -> NonZeroU32 {
        let mut s = random_session();
        while s == self.session {
            s = random_session();
        }
        self.session = s;
        s
    }

    /// The bound address (its port when `local` asked for port 0).
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The loop's address.
    pub fn server(&self) -> SocketAddr {
        self.server
    }

    /// Talks to another loop address from now on (a client bound before the loop, whose
    /// `--peer` it is, learns the loop's port this way).
    pub fn set_server(&mut self, server: SocketAddr) {
        self.server = server;
    }

    /// The socket, to send raw bytes (tests) or tune it.
    pub fn socket(&self) -> &UdpSocket {
        &self.socket
    }

    /// Sends a state, in the client's session (it replaces the state's own).
    pub fn send(&self, state: &State) -> io::Result<()> {
        let mut s = *state;
        s.session = self.session.get();
        self.socket.send_to(&s.to_bytes(), self.server).map(|_| ())
    }

    /// A pending command, if any (does not wait). Commands that would move the robot but
    /// belong to another session are skipped (counted in [`Client::other_session`]); the
    /// zero ones of any session are returned (their reason says why the robot must stand
    /// still, e.g. `session` while the loop still follows an earlier one).
    pub fn try_recv(&mut self) -> io::Result<Option<Command>> {
        loop {
            match self.socket.recv_from(&mut self.rx) {
                Ok((len, from)) => {
                    if from != self.server {
                        self.foreign += 1;
                        continue;
                    }
                    match Command::decode(&self.rx[..len.min(self.rx.len())]) {
                        Ok(c) if c.is_ok() && c.session != self.session.get() => {
                            self.other_session += 1;
                        }
                        Ok(c) => return Ok(Some(c)),
                        Err(_) => self.invalid += 1,
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// The newest of the pending commands (by the loop's sequence number), if any; the
    /// older ones are dropped. Does not wait.
    pub fn latest(&mut self) -> io::Result<Option<Command>> {
        let mut newest: Option<Command> = None;
        while let Some(c) = self.try_recv()? {
            if newest.is_none_or(|n| c.sequence > n.sequence) {
                newest = Some(c);
            }
        }
        Ok(newest)
    }

    /// The next command, waiting at most `timeout`.
    pub fn recv(&mut self, timeout: Duration) -> io::Result<Option<Command>> {
        let until = Instant::now() + timeout;
        loop {
            if let Some(c) = self.try_recv()? {
                return Ok(Some(c));
            }
            let now = Instant::now();
            if now >= until {
                return Ok(None);
            }
            self.wait_readable(until - now)?;
        }
    }

    /// Sends `state` and waits (at most `timeout`) for the first command of this session
    /// that has seen it (`session` the client's, `received ≥ state.sequence`): computed
    /// from it when `answers == state.sequence` and the reason is `Ok`, else the reason says
    /// why not. Older commands, and those of other sessions, are dropped.
    pub fn exchange(&mut self, state: &State, timeout: Duration) -> Result<Command, ClientError> {
        self.send(state)?;
        self.answer(state.sequence, timeout)
    }

    /// Waits (at most `timeout`) for the first command of this session that has seen the
    /// state numbered `sequence`, sent before: [`exchange`](Self::exchange)'s second half,
    /// for a client that sends to several loops before waiting for them.
    pub fn answer(&mut self, sequence: u64, timeout: Duration) -> Result<Command, ClientError> {
        let t0 = Instant::now();
        loop {
            let waited = t0.elapsed();
            let left = timeout.saturating_sub(waited);
            match self.recv(left)? {
                Some(c) if c.session == self.session.get() && c.received >= sequence => {
                    return Ok(c);
                }
                Some(_) => {}
                None => {
                    return Err(ClientError::Timeout { sequence, waited });
                }
            }
        }
    }

    fn wait_readable(&self, d: Duration) -> io::Result<()> {
        let mut fd = libc::pollfd {
            fd: self.socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: d.as_secs() as libc::time_t,
            tv_nsec: d.subsec_nanos() as libc::c_long,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask.
        let r = unsafe { libc::ppoll(&mut fd, 1, &ts, std::ptr::null()) };
        if r < 0 {
            let e = io::Error::last_os_error();
            if e.kind() != io::ErrorKind::Interrupted {
                return Err(e);
            }
        }
        Ok(())
    }
}
