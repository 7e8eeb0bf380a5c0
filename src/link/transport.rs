//! The byte pipes a controller outside the simulator is reached through: an emulator's
//! serial port over TCP, a serial device, a program's standard input and output. Reads wait
//! at most a given time (poll on the descriptor), so a silent peer is a timeout, not a hang.

use std::io::{Read, Write};
use std::os::fd::{AsRawFd, RawFd};
use std::process::Child;
use std::time::Duration;

/// One pipe: where bytes are read (with a timeout) and written; the process behind it, if
/// any, is ended when the pipe is dropped.
pub struct Transport {
    reader: Box<dyn Read + Send>,
    fd: RawFd,
    writer: Box<dyn Write + Send>,
    write_fd: RawFd,
    child: Option<Child>,
}

/// The process groups of the peers running now, ended by [`end_peers`] when the process is
/// interrupted (an exit from a signal runs no destructor).
static PEERS: std::sync::Mutex<Vec<i32>> = std::sync::Mutex::new(Vec::new());

/// Ends every peer process (emulator, controller process) of this process, with its group.
pub fn end_peers() {
    if let Ok(peers) = PEERS.lock() {
        for &pid in peers.iter() {
            // SAFETY: signals to process groups this process started and has not reaped.
            unsafe { libc::kill(-pid, libc::SIGKILL) };
        }
    }
}

/// Ends `child` and everything it started: every peer process is started as the leader of its
/// own group (a controller process's shell, a wrapper around the emulator), and the whole
/// group is ended, then the leader reaped.
pub(crate) fn end_group(child: &mut std::process::Child) {
    if let Ok(pid) = i32::try_from(child.id()) {
        // SAFETY: a signal to the group this process started `child` to lead.
        unsafe { libc::kill(-pid, libc::SIGKILL) };
    }
    let _ = child.kill();
    let _ = child.wait();
}

/// Waits until `fd` is ready for `events` or `timeout` passes (`TimedOut`).
fn wait(fd: RawFd, events: libc::c_short, timeout: Duration) -> std::io::Result<()> {
    let mut fds = libc::pollfd {
        fd,
        events,
        revents: 0,
    };
    let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
    // SAFETY: `fds` is one valid pollfd for the duration of the call.
    match unsafe { libc::poll(&mut fds, 1, ms) } {
        0 => Err(std::io::ErrorKind::TimedOut.into()),
        n if n < 0 => Err(std::io::Error::last_os_error()),
        _ => Ok(()),
    }
}

/// Makes writes to `fd` return at once when the peer reads nothing (a full pipe), so that
/// [`Transport::send`] can give up in time instead of blocking.
fn non_blocking(fd: RawFd) -> std::io::Result<()> {
    // SAFETY: F_GETFL and F_SETFL on a descriptor this transport holds open.
    unsafe {
        let flags = libc::fcntl(fd, libc::F_GETFL);
        if flags < 0 || libc::fcntl(fd, libc::F_SETFL, flags | libc::O_NONBLOCK) < 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

impl Transport {
    /// A pipe reading `reader` (whose descriptor is `fd`) and writing `writer` (descriptor
    /// `write_fd`), owning `child`.
    pub fn new(
        reader: Box<dyn Read + Send>,
        fd: RawFd,
        writer: Box<dyn Write + Send>,
        write_fd: RawFd,
        child: Option<Child>,
    ) -> std::io::Result<Self> {
        non_blocking(write_fd)?;
        if let (Some(c), Ok(mut peers)) = (&child, PEERS.lock()) {
            peers.extend(i32::try_from(c.id()));
        }
        Ok(Self {
            reader,
            fd,
            writer,
            write_fd,
            child,
        })
    }

    /// A TCP connection (to an emulator's serial port).
    pub fn tcp(stream: std::net::TcpStream, child: Option<Child>) -> std::io::Result<Self> {
        stream.set_nodelay(true)?;
        let fd = stream.as_raw_fd();
        let writer = stream.try_clone()?;
        let write_fd = writer.as_raw_fd();
        Self::new(Box::new(stream), fd, Box::new(writer), write_fd, child)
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
                    wait(self.write_fd, libc::POLLOUT, left)?;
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
        wait(self.fd, libc::POLLIN, timeout)?;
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
            if let (Ok(pid), Ok(mut peers)) = (i32::try_from(c.id()), PEERS.lock()) {
                peers.retain(|p| *p != pid);
            }
            end_group(c);
        }
    }
}

/// The rates a serial device is opened at, baud.
pub const BAUD_RATES: [u32; 8] = [9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600];

/// The termios speed of `baud`, if it is one of [`BAUD_RATES`].
fn speed(baud: u32) -> Option<libc::speed_t> {
    let speeds = [
        libc::B9600,
        libc::B19200,
        libc::B38400,
        libc::B57600,
        libc::B115200,
        libc::B230400,
        libc::B460800,
        libc::B921600,
    ];
    BAUD_RATES
        .iter()
        .position(|b| *b == baud)
        .map(|k| speeds[k])
}

/// Opens a serial device raw at `baud` (8 data bits, no parity, one stop bit, no flow
/// control).
pub fn serial(device: &std::path::Path, baud: u32) -> std::io::Result<Transport> {
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(device)?;
    let fd = file.as_raw_fd();
    let speed = speed(baud).ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{baud} baud is not a standard rate"),
        )
    })?;
    // SAFETY: `t` is a termios the calls fill and read; `fd` is open for the whole block.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        if libc::tcgetattr(fd, &mut t) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        libc::cfmakeraw(&mut t);
        libc::cfsetispeed(&mut t, speed);
        libc::cfsetospeed(&mut t, speed);
        t.c_cflag |= libc::CLOCAL | libc::CREAD;
        t.c_cflag &= !libc::CRTSCTS;
        if libc::tcsetattr(fd, libc::TCSANOW, &t) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        libc::tcflush(fd, libc::TCIOFLUSH);
    }
    let writer = file.try_clone()?;
    let write_fd = writer.as_raw_fd();
    Transport::new(Box::new(file), fd, Box::new(writer), write_fd, None)
}
