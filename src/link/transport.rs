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
    child: Option<Child>,
}

impl Transport {
    /// A pipe reading `reader` (whose descriptor is `fd`) and writing `writer`, owning `child`.
    pub fn new(
        reader: Box<dyn Read + Send>,
        fd: RawFd,
        writer: Box<dyn Write + Send>,
        child: Option<Child>,
    ) -> Self {
        Self {
            reader,
            fd,
            writer,
            child,
        }
    }

    /// A TCP connection (to an emulator's serial port).
    pub fn tcp(stream: std::net::TcpStream, child: Option<Child>) -> std::io::Result<Self> {
        stream.set_nodelay(true)?;
        let fd = stream.as_raw_fd();
        let writer = stream.try_clone()?;
        Ok(Self::new(Box::new(stream), fd, Box::new(writer), child))
    }

    /// Writes all of `bytes`.
    pub fn send(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.writer.write_all(bytes)?;
        self.writer.flush()
    }

    /// Reads what is there into `buf` within `timeout`: Ok(0) at the end of the stream,
    /// `TimedOut` if nothing came.
    pub fn receive(&mut self, buf: &mut [u8], timeout: Duration) -> std::io::Result<usize> {
        let mut fds = libc::pollfd {
            fd: self.fd,
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
        // SAFETY: `fds` is one valid pollfd for the duration of the call.
        let n = unsafe { libc::poll(&mut fds, 1, ms) };
        match n {
            0 => Err(std::io::ErrorKind::TimedOut.into()),
            n if n < 0 => Err(std::io::Error::last_os_error()),
            _ => self.reader.read(buf),
        }
    }

    /// Whether the process behind the pipe has exited, and how.
    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.child
            .as_mut()
            .and_then(|c| c.try_wait().ok().flatten())
    }
}

impl Drop for Transport {
    fn drop(&mut self) {
        if let Some(c) = self.child.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Opens a serial device raw at `baud` (8 data bits, no parity, one stop bit, no flow
/// control).
pub fn serial(device: &std::path::Path, baud: u32) -> std::io::Result<Transport> {
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(device)?;
    let fd = file.as_raw_fd();
    let speed = match baud {
        9600 => libc::B9600,
        19200 => libc::B19200,
        38400 => libc::B38400,
        57600 => libc::B57600,
        115200 => libc::B115200,
        230400 => libc::B230400,
        460800 => libc::B460800,
        921600 => libc::B921600,
        _ => {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("{baud} baud is not a standard rate"),
            ));
        }
    };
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
    Ok(Transport::new(Box::new(file), fd, Box::new(writer), None))
}
