//! Controllers outside the simulator, in the loop through the step protocol
//! (crates/cubli-protocol): the firmware on an emulated STM32F405 (processor in the loop), on
//! a real board over a serial port (hardware in the loop), or any program over its standard
//! input and output (software in the loop). In lockstep: each physics step the simulator's
//! sensors give the readings, the peer gives the command, the plant applies it.

mod board;
mod session;
mod transport;

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

pub use board::{Halves, HostSensing, LinkHandle, RemoteController, RemoteSensor, pair};
pub use session::{CONFIG_TIMEOUT, LinkError, LinkStats, STEP_TIMEOUT, Session, StepInput};
pub use transport::{Transport, end_peers};

/// The emulator, as found on the path (or named by `CUBLI_QEMU`).
pub const QEMU: &str = "qemu-system-arm";
/// The emulated clock: QEMU runs one instruction per nanosecond with `-icount shift=0`, and
/// its STM32F405 counts SysTick at the 168 MHz system clock, so a tick is 1e9 / 168e6
/// instructions.
pub const EMULATED_TICK_INSTRUCTIONS: f64 = 1e9 / 168e6;

/// Whether a board sends its telemetry (errors, rates, gains, its stack's depth) with every
/// reply: the configuration asks, or leaves it out for the shortest replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Telemetry {
    /// Sent with every reply (the gains' plots and the stack's depth need it).
    #[default]
    Asked,
    /// Left out: 64 bytes less a reply.
    Off,
}

/// Where the controller is (a sweep's manifest records it, so that its shards are read back
/// as the sweep that ran them).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Remote {
    /// A firmware ELF run on QEMU's netduinoplus2 (an STM32F405).
    Emulated(PathBuf, Telemetry),
    /// A board on a serial device at a baud rate.
    Serial(PathBuf, u32, Telemetry),
    /// A program started with this shell command line, spoken to over its stdin and stdout
    /// (asked for telemetry; it may send none), sent this input: the state, the fused IMU
    /// reading or the sensors' counts (`--input`).
    Process(String, session::StepInput),
    /// The firmware's code (`cubli_protocol::Onboard`) on a thread of this process, over a
    /// socket pair: the link and the protocol checked without a board.
    InProcess(Telemetry),
}

impl Remote {
    /// How messages name the peer.
    pub fn describe(&self) -> String {
        let peer = match self {
            Remote::Emulated(elf, _) => format!("the emulated board running {}", elf.display()),
            Remote::Serial(dev, baud, _) => {
                format!("the board on {} at {baud} baud", dev.display())
            }
            Remote::Process(cmd, _) => format!("the controller process '{cmd}'"),
            Remote::InProcess(_) => "the in-process board".into(),
        };
        match self.telemetry() {
            Telemetry::Asked => peer,
            Telemetry::Off => format!("{peer}, without telemetry"),
        }
    }

    /// Whether the configuration asks the peer for its telemetry.
    pub fn telemetry(&self) -> Telemetry {
        match self {
            Remote::Emulated(_, t) | Remote::Serial(_, _, t) | Remote::InProcess(t) => *t,
            Remote::Process(..) => Telemetry::Asked,
        }
    }

    /// The same peer with its telemetry left out (a process is always asked).
    pub fn without_telemetry(self) -> Self {
        match self {
            Remote::Emulated(elf, _) => Remote::Emulated(elf, Telemetry::Off),
            Remote::Serial(dev, baud, _) => Remote::Serial(dev, baud, Telemetry::Off),
            Remote::InProcess(_) => Remote::InProcess(Telemetry::Off),
            other => other,
        }
    }

    /// What computed the command of a run whose configuration names `law`, as summaries,
    /// tables and `trials.csv` name it: a process runs a law of its own, a board the law it
    /// was configured with.
    pub fn label(&self, law: crate::control::ControllerKind) -> String {
        let law = law.name();
        match self {
            Remote::Emulated(elf, _) => {
                format!("{law} on the emulated STM32F405 running {}", elf.display())
            }
            Remote::Serial(dev, _, _) => format!("{law} on the board at {}", dev.display()),
            Remote::Process(cmd, _) => format!("process '{cmd}'"),
            Remote::InProcess(_) => format!("{law} on the in-process board"),
        }
    }

    /// The file the peer is read from (the firmware ELF), which no output may overwrite.
    pub fn input_file(&self) -> Option<&Path> {
        match self {
            Remote::Emulated(elf, _) => Some(elf),
            _ => None,
        }
    }

    /// Whether the peer runs the estimator: a firmware does, a process when it is sent the
    /// IMU or the counts.
    pub fn estimates(&self) -> bool {
        !matches!(self, Remote::Process(_, session::StepInput::State))
    }

    /// Parses `DEVICE[,BAUD]` (115200 baud by default).
    pub fn serial(arg: &str) -> Result<Self, String> {
        let (dev, baud) = match arg.rsplit_once(',') {
            Some((d, b)) => (
                d,
                b.trim()
                    .parse::<u32>()
                    .map_err(|_| format!("--pil-serial: '{b}' is not a baud rate"))?,
            ),
            None => (arg, 115_200),
        };
        if !transport::BAUD_RATES.contains(&baud) {
            return Err(format!(
                "--pil-serial: {baud} baud is not one of {:?}",
                transport::BAUD_RATES
            ));
        }
        Ok(Remote::Serial(PathBuf::from(dev), baud, Telemetry::Asked))
    }

    /// Starts or opens the peer: the pipe to it, not yet configured.
    pub fn open(&self) -> Result<Transport, LinkError> {
        let io = |source| LinkError::Io {
            what: self.describe(),
            source,
        };
        match self {
            Remote::Emulated(elf, _) => emulate(elf).map_err(io),
            Remote::Serial(dev, baud, _) => transport::serial(dev, *baud).map_err(io),
            Remote::Process(cmd, _) => process(cmd).map_err(io),
            Remote::InProcess(_) => in_process().map_err(io),
        }
    }
}

/// The emulator to run: `CUBLI_QEMU` or [`QEMU`] on the path.
pub fn qemu_program() -> PathBuf {
    std::env::var_os("CUBLI_QEMU")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(QEMU))
}

/// Bytes of a firmware file read for its ELF and program headers.
const HEADERS_READ: u64 = 64 * 1024;

/// The STM32F405's flash, where a firmware's code and vector table are loaded.
const FLASH: std::ops::Range<u32> = 0x0800_0000..0x0810_0000;

/// Why `path` is not a firmware the emulated board can run, if it is not: a 32-bit
/// little-endian Arm ELF executable whose entry point (a Thumb address) lies in the flash of an
/// STM32F405, inside a segment loaded there from the file. Checked before the emulator starts,
/// which would otherwise lock up on such a file.
pub fn check_firmware(path: &Path) -> Result<(), String> {
    use std::io::Read;
    // The headers lie at the start; a firmware with its debug information may be large.
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read it: {e}"))?;
    if !meta.is_file() {
        return Err("is not a regular file".into());
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(HEADERS_READ).read_to_end(&mut bytes))
        .map_err(|e| format!("cannot read it: {e}"))?;
    let length = meta.len();
    let u16_at = |k: usize| {
        bytes
            .get(k..k + 2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
    };
    let u32_at = |k: usize| {
        bytes
            .get(k..k + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    if bytes.len() < 52 || bytes[..4] != *b"\x7fELF" {
        return Err(format!("is not an ELF file ({length} bytes)"));
    }
    if bytes[4] != 1 || bytes[5] != 1 {
        return Err("is not a 32-bit little-endian ELF (a Cortex-M firmware is)".into());
    }
    if u16_at(18) != Some(40) {
        return Err(format!(
            "is an ELF for another machine (e_machine {}), not Arm",
            u16_at(18).unwrap_or(0)
        ));
    }
    if u16_at(16) != Some(2) {
        return Err("is not an executable ELF (a firmware is linked to one)".into());
    }
    let entry = u32_at(24).unwrap_or(0);
    if entry & 1 == 0 || !FLASH.contains(&(entry & !1)) {
        return Err(format!(
            "has its entry point at {entry:#010x}, not a Thumb address in the STM32F405's flash \
             ({:#010x} to {:#010x})",
            FLASH.start, FLASH.end
        ));
    }
    let (phoff, phentsize, phnum) = (
        u32_at(28).unwrap_or(0) as usize,
        usize::from(u16_at(42).unwrap_or(0)),
        usize::from(u16_at(44).unwrap_or(0)),
    );
    let loaded = (0..phnum).any(|k| {
        let h = phoff + k * phentsize;
        let (Some(kind), Some(offset), Some(paddr), Some(size)) =
            (u32_at(h), u32_at(h + 4), u32_at(h + 12), u32_at(h + 16))
        else {
            return false;
        };
        kind == 1
            && u64::from(offset) + u64::from(size) <= length
            && (paddr..paddr.saturating_add(size)).contains(&(entry & !1))
    });
    if !loaded {
        return Err(
            "has no segment loaded into flash from the file that holds its entry point \
             (truncated?)"
                .into(),
        );
    }
    Ok(())
}

/// Whether the emulator can be started; else the error that says how to install it.
pub fn check_emulator() -> Result<(), LinkError> {
    let program = qemu_program();
    match Command::new(&program)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
    {
        Ok(_) => Ok(()),
        Err(source) => Err(LinkError::NoEmulator { program, source }),
    }
}

/// The emulator's command for `elf` with USART1 on the character device `serial` (e.g.
/// `tcp:127.0.0.1:PORT`), in its own process group: what `--pil` runs.
pub fn emulator(elf: &Path, serial: &str) -> Command {
    use std::os::unix::process::CommandExt;
    let mut c = Command::new(qemu_program());
    c.process_group(0)
        .args([
            "-machine",
            "netduinoplus2",
            "-display",
            "none",
            "-monitor",
            "none",
        ])
        // One instruction per virtual nanosecond: the SysTick counts in the replies are
        // instruction counts, the same on every run.
        .args(["-icount", "shift=0"])
        .arg("-serial")
        .arg(format!("{serial},nodelay=on"))
        .arg("-kernel")
        .arg(elf);
    c
}

/// Starts QEMU on `elf` with its USART1 connected to a socket of ours.
fn emulate(elf: &Path) -> std::io::Result<Transport> {
    let listener = TcpListener::bind("127.0.0.1:0")?;
    let port = listener.local_addr()?.port();
    listener.set_nonblocking(true)?;
    let mut child = emulator(elf, &format!("tcp:127.0.0.1:{port}"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()?;
    let start = Instant::now();
    let stream = loop {
        match listener.accept() {
            Ok((s, _)) => break s,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => return Err(e),
        }
        if let Some(status) = child.try_wait()? {
            let mut text = String::new();
            if let Some(mut err) = child.stderr.take() {
                use std::io::Read;
                // What the group left running is ended first: it may hold the pipe open.
                transport::end_group(&mut child);
                let _ = err.read_to_string(&mut text);
            }
            return Err(std::io::Error::other(format!(
                "the emulator exited ({status}) before connecting: {}",
                text.trim()
            )));
        }
        if start.elapsed() > CONFIG_TIMEOUT * 5 {
            transport::end_group(&mut child);
            return Err(std::io::ErrorKind::TimedOut.into());
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    stream.set_nonblocking(false)?;
    Transport::tcp(stream, Some(child))
}

/// Runs the firmware's code on a thread, answering over one end of a socket pair until the
/// other end closes.
fn in_process() -> std::io::Result<Transport> {
    use std::io::{Read, Write};
    use std::os::unix::net::UnixStream;
    let (host, mut board) = UnixStream::pair()?;
    std::thread::spawn(move || {
        let mut decoder = cubli_protocol::Decoder::new();
        let mut onboard = cubli_protocol::Onboard::new(Default::default());
        let mut buf = [0u8; 512];
        while let Ok(n) = board.read(&mut buf) {
            if n == 0 {
                break;
            }
            for &b in &buf[..n] {
                if let Some(frame) = decoder.push(b) {
                    let out = onboard.handle(frame, |f| {
                        f();
                        0
                    });
                    if board.write_all(out).is_err() {
                        return;
                    }
                }
            }
        }
    });
    let writer = host.try_clone()?;
    Transport::new(host, writer, None)
}

/// Starts `cmd` through the shell, its stdin and stdout the pipe (its stderr stays ours).
fn process(cmd: &str) -> std::io::Result<Transport> {
    use std::os::unix::process::CommandExt;
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(cmd)
        // Its own process group, ended as a whole with the run (the shell's children too).
        .process_group(0)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()?;
    let stdout = child.stdout.take().ok_or(std::io::ErrorKind::BrokenPipe)?;
    let stdin = child.stdin.take().ok_or(std::io::ErrorKind::BrokenPipe)?;
    Transport::new(stdout, stdin, Some(child))
}
