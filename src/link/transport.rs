//! The byte pipes a controller outside the simulator is reached through: an emulator's
//! serial port over TCP, a serial device, a program's standard input and output. Reads wait
//! at most a given time (poll on the descriptor), so a silent peer is a timeout, not a hang.

use std::io::{Read, Write};
use std::os::fd::{AsFd, BorrowedFd};
use std::process::Child;
use std::time::Duration;

use rustix::event::{PollFd, PollFlags, Timespec};
use rustix::process::{Pid, Signal};

/// A readable end with its descriptor (to wait on).
trait ReadEnd: Read + AsFd + Send {}
impl<T: Read + AsFd + Send> ReadEnd for T {}

/// A writable end with its descriptor.
trait WriteEnd: Write + AsFd + Send {}
impl<T: Write + AsFd + Send> WriteEnd for T {}

/// One pipe: where bytes are read (with a timeout) and written; the process behind it, if
/// any, is ended when the pipe is dropped.
pub struct Transport {
    reader: Box<dyn ReadEnd>,
    writer: Box<dyn WriteEnd>,
    child: Option<Child>,
}

/// The process groups of the peers running now, ended by [`end_peers`] when the process is
/// interrupted (an exit from a signal runs no destructor).
static PEERS: std::sync::Mutex<Vec<Pid>> = std::sync::Mutex::new(Vec::new());

/// Ends every peer process (emulator, controller process) of this process, with its group.
pub fn end_peers() {
    if let Ok(peers) = PEERS.lock() {
        for &pid in peers.iter() {
            end_tree(pid);
        }
    }
}

/// Ends `child` and everything it started: every peer process is started as the leader of its
/// own group (a controller process's shell, a wrapper around the emulator), and the whole
/// group is ended, with every process descended from it (one that left the group or the
/// session, `setsid`), then the leader reaped.
pub(crate) fn end_group(child: &mut std::process::Child) {
    end_tree(Pid::from_child(child));
    let _ = child.kill();
    let _ = child.wait();
}

/// Stops `root`'s group and every descendant of `root` (found again until no new one comes:
/// a stopped process starts none), then kills them all. A process is found by its parent, so
/// one whose parent exited before (a daemon's double fork) is no longer reached.
fn end_tree(root: Pid) {
    let _ = rustix::process::kill_process_group(root, Signal::STOP);
    let mut tree = vec![root];
    loop {
        let found: Vec<Pid> = parents()
            .into_iter()
            .filter(|(pid, parent)| tree.contains(parent) && !tree.contains(pid))
            .map(|(pid, _)| pid)
            .collect();
        if found.is_empty() {
            break;
        }
        for &pid in &found {
            let _ = rustix::process::kill_process(pid, Signal::STOP);
        }
        tree.extend(found);
    }
    let _ = rustix::process::kill_process_group(root, Signal::KILL);
    for &pid in &tree {
        let _ = rustix::process::kill_process(pid, Signal::KILL);
    }
}

/// (process, its parent) for every process in /proc (none where there is no /proc).
fn parents() -> Vec<(Pid, Pid)> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(|e| {
        let name = e.ok()?.file_name();
        let pid = Pid::from_raw(name.to_str()?.parse().ok()?)?;
        let stat = std::fs::read_to_string(format!("/proc/{}/stat", pid.as_raw_nonzero())).ok()?;
        // "pid (command) state ppid ...": the command may hold spaces and parentheses.
        let rest = &stat[stat.rfind(')')? + 1..];
        let parent = Pid::from_raw(rest.split_whitespace().nth(1)?.parse().ok()?)?;
        Some((pid, parent))
    })
    .collect()
}

/// Waits until `fd` is ready for `events` or `timeout` passes (`TimedOut`).
fn wait(fd: BorrowedFd<'_>, events: PollFlags, timeout: Duration) -> std::io::Result<()> {
    let mut fds = [PollFd::from_borrowed_fd(fd, events)];
    let timeout = Timespec {
        tv_sec: timeout.as_secs().min(i64::MAX as u64) as i64,
        tv_nsec: i64::from(timeout.subsec_nanos()),
    };
    match rustix::event::poll(&mut fds, Some(&timeout))? {
        0 => Err(std::io::ErrorKind::TimedOut.into()),
        _ => Ok(()),
    }
}

impl Transport {
    /// A pipe reading `reader` and writing `writer` (whose writes are made non-blocking, so
    /// that [`Transport::send`] can give up in time when the peer reads nothing), owning
    /// `child`.
    pub fn new<R, W>(reader: R, writer: W, child: Option<Child>) -> std::io::Result<Self>
    where
        R: Read + AsFd + Send + 'static,
        W: Write + AsFd + Send + 'static,
    {
        let flags = rustix::fs::fcntl_getfl(&writer)?;
        rustix::fs::fcntl_setfl(&writer, flags | rustix::fs::OFlags::NONBLOCK)?;
        if let (Some(c), Ok(mut peers)) = (&child, PEERS.lock()) {
            peers.push(Pid::from_child(c));
        }
        Ok(Self {
            reader: Box::new(reader),
            writer: Box::new(writer),
            child,
        })
    }

    /// A TCP connection (to an emulator's serial port).
    pub fn tcp(stream: std::net::TcpStream, child: Option<Child>) -> std::io::Result<Self> {
        stream.set_nodelay(true)?;
        let writer = stream.try_clone()?;
        Self::new(stream, writer, child)
    }

    /// Writes all of `bytes` within `timeout` (`TimedOut` when the peer takes nothing in).
    pub fn send(&mut self, bytes: &[u8], timeout: Duration) -> std::io::Result<()> {
        let deadline = std::time::Instant::now() + timeout;
        let mut rest = bytes;
        while !rest.is_empty() {
            match self.writer.write(rest) {
                Ok(0) => return Err(std::io::ErrorKind::WriteZero.into()),
                Ok(n) => rest = &rest[n..],
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    let left = deadline.saturating_duration_since(std::time::Instant::now());
                    wait(self.writer.as_fd(), PollFlags::OUT, left)?;
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    /// Reads what is there into `buf` within `timeout`: Ok(0) at the end of the stream,
    /// `TimedOut` if nothing came.
    pub fn receive(&mut self, buf: &mut [u8], timeout: Duration) -> std::io::Result<usize> {
        wait(self.reader.as_fd(), PollFlags::IN, timeout)?;
        match self.reader.read(buf) {
            // A socket shares its non-blocking flag with its writing clone.
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                Err(std::io::ErrorKind::Interrupted.into())
            }
            r => r,
        }
    }

    /// How the process behind the pipe ended (waiting up to half a second for it), with what
    /// it wrote to its standard error where that was kept.
    pub fn exit_report(&mut self) -> Option<String> {
        let c = self.child.as_mut()?;
        let start = std::time::Instant::now();
        let status = loop {
            match c.try_wait() {
                Ok(Some(s)) => break s,
                Ok(None) if start.elapsed() < Duration::from_millis(500) => {
                    std::thread::sleep(Duration::from_millis(10));
                }
                _ => return None,
            }
        };
        let mut text = String::new();
        if let Some(mut err) = c.stderr.take() {
            let _ = err.read_to_string(&mut text);
        }
        let text = text.trim();
        Some(if text.is_empty() {
            format!("it exited: {status}")
        } else {
            format!("it exited: {status}: {text}")
        })
    }
}

impl Drop for Transport {
    fn drop(&mut self) {
        if let Some(c) = self.child.as_mut() {
            if let Ok(mut peers) = PEERS.lock() {
                let pid = Pid::from_child(c);
                peers.retain(|p| *p != pid);
            }
            end_group(c);
        }
    }
}

/// The rates a serial device is opened at, baud.
pub const BAUD_RATES: [u32; 11] = [
    9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, 1_000_000, 1_500_000, 2_000_000,
];

/// Opens a serial device raw at `baud`, one of [`BAUD_RATES`] (8 data bits, no parity, one
/// stop bit, no flow control).
pub fn serial(device: &std::path::Path, baud: u32) -> std::io::Result<Transport> {
    use rustix::termios::{self, ControlModes, OptionalActions, QueueSelector};
    if !BAUD_RATES.contains(&baud) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{baud} baud is not a standard rate"),
        ));
    }
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(device)?;
    let mut t = termios::tcgetattr(&file)?;
    t.make_raw();
    t.set_speed(baud)?;
    t.control_modes |= ControlModes::CLOCAL | ControlModes::CREAD;
    t.control_modes -= ControlModes::CRTSCTS;
    termios::tcsetattr(&file, OptionalActions::Now, &t)?;
    termios::tcflush(&file, QueueSelector::IOFlush)?;
    let writer = file.try_clone()?;
    Transport::new(file, writer, None)
}
