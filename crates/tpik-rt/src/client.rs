//! The robot's side: a small blocking client of the loop (a simulator's hardware-in-the-loop
//! mode, a test, a bridge to a real vehicle). It encodes [`State`]s, decodes [`Command`]s,
//! ignores datagrams from anyone but the loop, and never allocates once bound.

use std::fmt;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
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
    rx: [u8; 2 * COMMAND_MAX],
    /// Datagrams ignored because they came from another address than the loop's.
    pub foreign: u64,
    /// Datagrams from the loop that were not valid commands.
    pub invalid: u64,
}

impl Client {
    /// Binds `local` (the loop's `--peer`) and talks to the loop at `server` (its
    /// `--bind`).
    pub fn bind(local: SocketAddr, server: SocketAddr) -> io::Result<Self> {
        let socket = UdpSocket::bind(local)?;
        socket.set_nonblocking(true)?;
        Ok(Self {
            socket,
            server,
            rx: [0; 2 * COMMAND_MAX],
            foreign: 0,
            invalid: 0,
        })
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

    /// Sends a state.
    pub fn send(&self, state: &State) -> io::Result<()> {
        self.socket
            .send_to(&state.to_bytes(), self.server)
            .map(|_| ())
    }

    /// A pending command, if any (does not wait).
    pub fn try_recv(&mut self) -> io::Result<Option<Command>> {
        loop {
            match self.socket.recv_from(&mut self.rx) {
                Ok((len, from)) => {
                    if from != self.server {
                        self.foreign += 1;
                        continue;
                    }
                    match Command::decode(&self.rx[..len.min(self.rx.len())]) {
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

    /// Sends `state` and waits (at most `timeout`) for the first command that has seen it
    /// (`received ≥ state.sequence`): computed from it when `answers == state.sequence`
    /// and the reason is `Ok`, else the reason says why not. Older commands are dropped.
    pub fn exchange(&mut self, state: &State, timeout: Duration) -> Result<Command, ClientError> {
        let t0 = Instant::now();
        self.send(state)?;
        loop {
            let waited = t0.elapsed();
            let left = timeout.saturating_sub(waited);
            match self.recv(left)? {
                Some(c) if c.received >= state.sequence => return Ok(c),
                Some(_) => {}
                None => {
                    return Err(ClientError::Timeout {
                        sequence: state.sequence,
                        waited,
                    });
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
