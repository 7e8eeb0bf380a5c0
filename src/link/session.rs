//! The host's side of the step protocol: the configuration handshake, then one step and its
//! reply at a time, resending what the peer refused or did not answer.

use std::time::{Duration, Instant};

use cubli_protocol::message::{Config, Input, Ready, Reply, Step};
use cubli_protocol::{Decoder, Kind, MAX_FRAME, Refusal, RefusalCode, VERSION, encode};

use super::transport::Transport;

/// How long the peer has to answer the configuration, in all.
pub const CONFIG_TIMEOUT: Duration = Duration::from_secs(2);
/// How long one step may wait for its reply before the peer counts as stopped.
pub const STEP_TIMEOUT: Duration = Duration::from_secs(2);
/// How often the configuration is sent again while unanswered (a board still booting drops
/// what it gets before its serial port is on).
const CONFIG_RETRY: Duration = Duration::from_millis(200);
/// How many times a refused or damaged step is sent again before giving up.
const RETRIES: u32 = 3;

/// What the link counted over a run.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct LinkStats {
    /// Step frames exchanged.
    pub steps: u64,
    /// How many times the configuration was sent (more than once: a board still booting).
    pub config_sent: u64,
    /// Steps sent again (refused or damaged); the configuration's repeats while the peer
    /// starts are in `config_sent`.
    pub resent: u64,
    /// Frames refused: by the peer (a refusal frame) or by the host (a damaged reply).
    pub refused: u64,
    /// The peer's ticks per step: count, sum and largest (steps that ran the law only).
    pub tick_steps: u64,
    /// Sum of the ticks.
    pub ticks: u64,
    /// Largest ticks of one step.
    pub ticks_max: u32,
    /// Wall time spent waiting for replies, s.
    pub wait_s: f64,
    /// Instructions per tick where the peer is emulated (QEMU counts instructions exactly).
    pub instructions_per_tick: Option<f64>,
    /// The processor clock the peer's ready frame reported, Hz, where its ticks count cycles
    /// (a board: 168 MHz once its PLL locked, 16 MHz on its internal oscillator otherwise).
    pub clock_hz: Option<u32>,
    /// The deepest the peer's stack has been, bytes, where its telemetry says.
    pub stack_bytes: Option<u32>,
    /// Whether the peer said it sends its replies by interrupt (a board) rather than by
    /// waiting on the line, where its ticks count cycles.
    pub replies_by_interrupt: Option<bool>,
    /// What the steps carried (in JSON: "state", "imu" or "counts").
    pub reads: StepInput,
    /// Whether the configuration asked the peer for its telemetry (`--no-telemetry`: not).
    pub telemetry_asked: bool,
}

/// What a link's steps carry: the configuration's input kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StepInput {
    /// The measured state.
    #[default]
    State,
    /// The fused IMU reading.
    Imu,
    /// Every IMU's and encoder's counts.
    Counts,
}

impl StepInput {
    /// The input kind of `input`.
    pub fn of(input: &Input) -> Self {
        match input {
            Input::Measured => StepInput::State,
            Input::Estimated { .. } => StepInput::Imu,
            Input::Counted { .. } => StepInput::Counts,
        }
    }
}

impl LinkStats {
    /// The mean ticks per step that ran the law.
    pub fn mean_ticks(&self) -> Option<f64> {
        (self.tick_steps > 0).then(|| self.ticks as f64 / self.tick_steps as f64)
    }
}

impl std::fmt::Display for LinkStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let reads = match self.reads {
            StepInput::Counts => " of the sensors' counts",
            StepInput::Imu => " of the fused IMU reading",
            StepInput::State => " of the measured state",
        };
        write!(
            f,
            "{} steps{reads} exchanged, {} resent, {} refused; {:.1} us per exchange",
            self.steps,
            self.resent,
            self.refused,
            1e6 * self.wait_s / self.steps.max(1) as f64
        )?;
        if self.config_sent > 1 {
            write!(
                f,
                "; the configuration sent {} times while the peer started",
                self.config_sent
            )?;
        }
        match (self.mean_ticks(), self.instructions_per_tick) {
            (Some(m), Some(k)) => write!(
                f,
                "; {:.0} instructions per control step, emulated (largest {:.0})",
                m * k,
                f64::from(self.ticks_max) * k
            ),
            (Some(m), None) => write!(
                f,
                "; {m:.0} cycles per control step (largest {})",
                self.ticks_max
            ),
            _ => Ok(()),
        }?;
        if let Some(hz) = self.clock_hz {
            write!(
                f,
                "; its clock {} MHz",
                crate::format::num(f64::from(hz) / 1e6)
            )?;
        }
        if let Some(by) = self.replies_by_interrupt {
            let how = if by {
                "by interrupt"
            } else {
                "by waiting on the line"
            };
            write!(f, "; its replies sent {how}")?;
        }
        if !self.telemetry_asked {
            write!(f, "; its telemetry left out")?;
        }
        match self.stack_bytes {
            Some(b) => write!(f, "; its stack {b} bytes at the deepest"),
            None => Ok(()),
        }
    }
}

/// Why the link failed.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The peer gave no ready frame in time.
    #[error("{what} did not answer the configuration within {} s{}", CONFIG_TIMEOUT.as_secs(),
            heard.as_ref().map(|h| format!("; it sent {h}")).unwrap_or_else(|| "; it sent nothing".into()))]
    NoAnswer {
        /// The peer, as the message names it.
        what: String,
        /// What came back instead, if anything.
        heard: Option<String>,
    },
    /// The peer stopped answering.
    #[error("{what} stopped answering at step {step} (no reply within {} s){}", STEP_TIMEOUT.as_secs(),
            not_frames(*junk))]
    Stopped {
        /// The peer.
        what: String,
        /// The step that got no answer.
        step: u64,
        /// Bytes it sent since its last frame, none of them a frame.
        junk: u64,
    },
    /// The peer closed the pipe.
    #[error("{what} closed the connection at step {step}{}", status.as_ref().map(|s| format!("; {s}")).unwrap_or_default())]
    Closed {
        /// The peer.
        what: String,
        /// The step.
        step: u64,
        /// How its process ended, if known.
        status: Option<String>,
    },
    /// The peer speaks another protocol version.
    #[error("{what} speaks protocol version {theirs}; this simulator speaks version {VERSION}")]
    Version {
        /// The peer.
        what: String,
        /// Its version.
        theirs: u8,
    },
    /// The peer's ready frame cannot be taken.
    #[error("{what} answered the configuration with a ready frame that {why}")]
    Ready {
        /// The peer.
        what: String,
        /// What is wrong with it.
        why: String,
    },
    /// The peer refused a frame for good.
    #[error("{what} refused {frame}: {why}")]
    Refused {
        /// The peer.
        what: String,
        /// Which frame.
        frame: String,
        /// Its reason, or what came back.
        why: String,
    },
    /// The emulator cannot be started.
    #[error("cannot start {} ({source}): --pil needs QEMU's Arm system emulator; on Debian or \
             Ubuntu: apt-get install qemu-system-arm", program.display())]
    NoEmulator {
        /// The program tried.
        program: std::path::PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The pipe failed.
    #[error("the link to {what} failed: {source}")]
    Io {
        /// The peer.
        what: String,
        /// What the system said.
        source: std::io::Error,
    },
}

fn reason(code: RefusalCode) -> &'static str {
    match code {
        RefusalCode::Crc => "bad CRC",
        RefusalCode::Version => "wrong protocol version",
        RefusalCode::Length => "a payload of the wrong length",
        RefusalCode::Kind => "a frame kind it does not take",
        RefusalCode::NotConfigured => "a step before the configuration",
        RefusalCode::Config => "a configuration it cannot run",
        RefusalCode::Other => "an unknown reason",
    }
}

/// `n` bytes that held no frame, as messages name them.
fn junk_bytes(n: u64) -> String {
    match n {
        1 => "1 byte that is not a frame".into(),
        n => format!("{n} bytes that are not a frame"),
    }
}

/// The clause of a message for `n` bytes that held no frame; empty for none.
fn not_frames(n: u64) -> String {
    match n {
        0 => String::new(),
        n => format!("; it sent {}", junk_bytes(n)),
    }
}

/// What one wait for a frame gave.
enum Heard {
    Frame(Kind, u16, Vec<u8>),
    Damaged(cubli_protocol::FrameError),
    Nothing,
}

/// A frame that could not be read, as messages name it.
fn damage(e: &cubli_protocol::FrameError) -> String {
    use cubli_protocol::FrameError;
    match e {
        FrameError::Crc { .. } => "a frame with a bad CRC".into(),
        FrameError::Version { got, .. } => format!("a frame of protocol version {got}"),
        FrameError::Length { .. } => "a frame header with a length over the largest payload".into(),
        FrameError::Kind { .. } => "a frame of a kind the protocol does not have".into(),
    }
}

/// A frame of the wrong kind or sequence, as messages name it.
fn unexpected(kind: Kind, seq: u16, payload: &[u8]) -> String {
    format!("a {kind:?} frame (sequence {seq}, {} bytes)", payload.len())
}

/// One peer, configured or not.
pub struct Session {
    transport: Transport,
    what: String,
    decoder: Decoder,
    buf: Vec<u8>,
    at: usize,
    filled: usize,
    seq: u16,
    out: Vec<u8>,
    stats: LinkStats,
    /// Bytes heard since the last whole frame: what a peer sent that is no frame.
    junk: u64,
    /// The channels the peer's ready frame named.
    channels: Vec<crate::control::Channel>,
}

impl Session {
    /// A session over `transport` with the peer called `what` in messages.
    pub fn new(transport: Transport, what: impl Into<String>) -> Self {
        Self {
            transport,
            what: what.into(),
            decoder: Decoder::new(),
            buf: vec![0; 4096],
            at: 0,
            filled: 0,
            seq: 0,
            out: vec![0; MAX_FRAME],
            channels: Vec::new(),
            stats: LinkStats::default(),
            junk: 0,
        }
    }

    /// What the link counted so far.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// Counts the peer's ticks as `k` instructions each (an emulated peer).
    pub fn count_instructions(&mut self, k: f64) {
        self.stats.instructions_per_tick = Some(k);
    }

    fn io(&self, source: std::io::Error) -> LinkError {
        LinkError::Io {
            what: self.what.clone(),
            source,
        }
    }

    /// Sends a frame within [`STEP_TIMEOUT`].
    fn send(&mut self, kind: Kind, seq: u16, payload: &[u8]) -> Result<(), LinkError> {
        self.send_within(kind, seq, payload, STEP_TIMEOUT)
    }

    fn send_within(
        &mut self,
        kind: Kind,
        seq: u16,
        payload: &[u8],
        timeout: Duration,
    ) -> Result<(), LinkError> {
        let n = encode(kind, seq, payload, &mut self.out).expect("payloads fit a frame");
        let frame = self.out[..n].to_vec();
        match self.transport.send(&frame, timeout) {
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => Err(LinkError::Stopped {
                what: self.what.clone(),
                step: self.stats.steps,
                junk: self.junk,
            }),
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(LinkError::Closed {
                what: self.what.clone(),
                step: self.stats.steps,
                status: self.transport.exit_report(),
            }),
            r => r.map_err(|e| self.io(e)),
        }
    }

    /// Waits until `deadline` for the next frame.
    fn hear(&mut self, deadline: Instant, step: u64) -> Result<Heard, LinkError> {
        loop {
            while self.at < self.filled {
                let b = self.buf[self.at];
                self.at += 1;
                self.junk += 1;
                match self.decoder.push(b) {
                    Some(Ok(f)) => {
                        self.junk = 0;
                        return Ok(Heard::Frame(f.kind, f.seq, f.payload.to_vec()));
                    }
                    // A whole frame of another version is no damage: the peer speaks it.
                    Some(Err(cubli_protocol::FrameError::Version { got, .. })) => {
                        return Err(LinkError::Version {
                            what: self.what.clone(),
                            theirs: got,
                        });
                    }
                    Some(Err(e)) => return Ok(Heard::Damaged(e)),
                    None => {}
                }
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(Heard::Nothing);
            }
            match self.transport.receive(&mut self.buf, left) {
                Ok(0) => {
                    return Err(LinkError::Closed {
                        what: self.what.clone(),
                        step,
                        status: self.transport.exit_report(),
                    });
                }
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => {
                    return Err(LinkError::Closed {
                        what: self.what.clone(),
                        step,
                        status: self.transport.exit_report(),
                    });
                }
                Ok(n) => {
                    self.at = 0;
                    self.filled = n;
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return Ok(Heard::Nothing),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.io(e)),
            }
        }
    }

    fn refusal(&self, payload: &[u8], frame: &str) -> LinkError {
        match Refusal::decode(payload) {
            Ok(r) if r.code == RefusalCode::Version => LinkError::Version {
                what: self.what.clone(),
                theirs: r.version,
            },
            Ok(r) => LinkError::Refused {
                what: self.what.clone(),
                frame: frame.into(),
                why: reason(r.code).into(),
            },
            Err(_) => LinkError::Refused {
                what: self.what.clone(),
                frame: frame.into(),
                why: format!("a refusal it could not state ({} bytes)", payload.len()),
            },
        }
    }

    /// The channels the peer named in its ready frame.
    pub fn channels(&self) -> &[crate::control::Channel] {
        &self.channels
    }

    /// Sends the configuration until it is taken (within [`CONFIG_TIMEOUT`]).
    pub fn configure(&mut self, config: &Config) -> Result<Ready, LinkError> {
        let mut payload = vec![0u8; cubli_protocol::MAX_PAYLOAD];
        let payload = config
            .encode(&mut payload)
            .expect("a configuration fits a frame")
            .to_vec();
        self.stats.reads = StepInput::of(&config.input);
        self.stats.telemetry_asked = config.telemetry;
        let start = Instant::now();
        let seq = self.next_seq();
        let mut sent = 0u64;
        let (mut frame, mut damaged) = (None, None);
        // Sent again while unanswered (a board booting): counted in `config_sent`, apart from
        // the resends of damaged frames.
        while start.elapsed() < CONFIG_TIMEOUT {
            let left = CONFIG_TIMEOUT.saturating_sub(start.elapsed());
            match self.send_within(Kind::Config, seq, &payload, left) {
                Err(LinkError::Stopped { .. }) => break,
                r => r?,
            }
            sent += 1;
            self.stats.config_sent = sent;
            let deadline = (Instant::now() + CONFIG_RETRY).min(start + CONFIG_TIMEOUT);
            loop {
                match self.hear(deadline, 0)? {
                    Heard::Frame(Kind::Ready, s, p) if s == seq => {
                        let ready = Ready::decode(&p).map_err(|e| LinkError::Ready {
                            what: self.what.clone(),
                            why: match e {
                                Ok(why) => format!(
                                    "does not read ({} bytes: {why}; one is {} bytes and its \
                                     channels')",
                                    p.len(),
                                    Ready::SIZE
                                ),
                                Err((k, why)) => {
                                    format!("names channel {k}, which cannot be recorded: {why}")
                                }
                            },
                        })?;
                        self.channels = (ready.channels().iter())
                            .map(|c| crate::control::Channel::new(c.name(), c.unit()))
                            .collect();
                        self.stats.clock_hz =
                            (ready.ticks == 1 && ready.clock_hz > 0).then_some(ready.clock_hz);
                        self.stats.replies_by_interrupt =
                            (ready.ticks == 1).then_some(ready.flags & Ready::BY_INTERRUPT != 0);
                        return Ok(ready);
                    }
                    Heard::Frame(Kind::Refused, _, p) => {
                        let e = self.refusal(&p, "the configuration");
                        match Refusal::decode(&p) {
                            Ok(r) if r.code == RefusalCode::Crc => break,
                            _ => return Err(e),
                        }
                    }
                    Heard::Frame(k, s, p) => frame = Some(unexpected(k, s, &p)),
                    Heard::Damaged(e) => {
                        self.stats.refused += 1;
                        damaged = Some(damage(&e));
                    }
                    Heard::Nothing => break,
                }
            }
        }
        // Bytes that held no frame say more than the last damage read in them.
        let heard = match (self.junk, damaged) {
            (0, damaged) => frame.or(damaged),
            (n, Some(d)) => Some(format!("{}, the last read as {d}", junk_bytes(n))),
            (n, None) => Some(junk_bytes(n)),
        };
        Err(LinkError::NoAnswer {
            what: self.what.clone(),
            heard,
        })
    }

    fn next_seq(&mut self) -> u16 {
        self.seq = self.seq.wrapping_add(1);
        self.seq
    }

    /// Exchanges one step for its reply: a refused or damaged frame is sent again (the peer
    /// answers a repeated sequence number with its last reply); `step` names it in errors.
    pub fn step(&mut self, s: &Step, step: u64) -> Result<Reply, LinkError> {
        let seq = self.next_seq();
        let mut payload = [0u8; Step::MAX];
        let payload = s.encode(&mut payload);
        let started = Instant::now();
        let mut tries = 0;
        let mut last = String::new();
        let reply = 'send: loop {
            if tries > RETRIES {
                return Err(LinkError::Refused {
                    what: self.what.clone(),
                    frame: format!("step {step} {} times", RETRIES + 1),
                    why: format!(
                        "what came back could not be read; the last: {last}{}",
                        not_frames(self.junk)
                    ),
                });
            }
            if tries > 0 {
                self.stats.resent += 1;
            }
            tries += 1;
            self.send(Kind::Step, seq, payload)?;
            let deadline = Instant::now() + STEP_TIMEOUT;
            loop {
                match self.hear(deadline, step)? {
                    Heard::Frame(Kind::Reply, s, p) if s == seq => {
                        match Reply::decode(&p, self.channels.len()) {
                            Ok(r) => break 'send r,
                            Err(why) => {
                                self.stats.refused += 1;
                                last = format!(
                                    "a reply of {} bytes that does not read: {why} (a reply is {} to \
                                 {} bytes)",
                                    p.len(),
                                    Reply::size(false, false),
                                    Reply::MAX
                                );
                                continue 'send;
                            }
                        }
                    }
                    Heard::Frame(Kind::Refused, _, p) => {
                        self.stats.refused += 1;
                        match Refusal::decode(&p) {
                            Ok(r) if r.code == RefusalCode::Crc => {
                                last = "a refusal of the step as damaged (bad CRC)".into();
                                continue 'send;
                            }
                            _ => return Err(self.refusal(&p, &format!("step {step}"))),
                        }
                    }
                    // A late answer to an earlier frame.
                    Heard::Frame(..) => {}
                    Heard::Damaged(e) => {
                        self.stats.refused += 1;
                        last = damage(&e);
                        continue 'send;
                    }
                    Heard::Nothing => {
                        return Err(LinkError::Stopped {
                            what: self.what.clone(),
                            step,
                            junk: self.junk,
                        });
                    }
                }
            }
        };
        self.stats.wait_s += started.elapsed().as_secs_f64();
        self.stats.steps += 1;
        if s.control && reply.ticks > 0 {
            self.stats.tick_steps += 1;
            self.stats.ticks += u64::from(reply.ticks);
            self.stats.ticks_max = self.stats.ticks_max.max(reply.ticks);
        }
        if let Some(t) = reply.telemetry.filter(|t| t.stack > 0) {
            self.stats.stack_bytes = Some(self.stats.stack_bytes.unwrap_or(0).max(t.stack));
        }
        Ok(reply)
    }
}
