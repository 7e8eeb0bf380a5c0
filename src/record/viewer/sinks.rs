//! Where a recording goes: a file (complete or absent, never half-written under its name) and
//! optionally a live viewer, which may be missing, stop reading or die without stalling the run.
//!
//! A gRPC stream to a viewer that does not read blocks its caller (and one to a port where no
//! viewer listens blocks forever when dropped), so the live stream is owned by a thread of its
//! own, fed through a bounded queue that the run never waits on: when the viewer falls behind
//! for [`STALL`] or the queue fills, the live stream is dropped with one notice and the file goes
//! on. A stream whose viewer went away is abandoned rather than dropped.

use std::fs::File;
use std::io::BufReader;
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::time::{Duration, Instant};

use rerun::blueprint::Blueprint;
use rerun::{RecordingStream, RecordingStreamBuilder, RecordingStreamResult};

use super::address::{Live, SPAWN_TIMEOUT, viewer_address};
use crate::record::file::{Naming, Pending};

const APP_ID: &str = "cubli";
const DEFAULT_PORT: u16 = 9876;
/// Messages the live queue holds before the viewer counts as not keeping up.
const QUEUE: usize = 512;
/// How long the viewer may take no message while some wait before it is dropped.
pub const STALL: Duration = Duration::from_secs(2);
/// How long the end of a run waits for the viewer to take the last data.
const CLOSE_TIMEOUT: Duration = Duration::from_secs(3);

/// The file being written: under a temporary name until it is complete and verified.
pub struct FileOut {
    // Dropped first: the stream writes its footer into the temporary file, which `pending`
    // then removes unless the file was finished.
    pub stream: RecordingStream,
    pending: Pending,
}

/// Opens the file stream, failing early (before any run) if the file cannot be created.
pub fn open_file(
    path: &Path,
    naming: Naming,
    recording_id: &str,
    blueprint: Blueprint,
) -> Result<FileOut, std::io::Error> {
    let (pending, file) = Pending::create(path, naming)?;
    drop(file);
    let stream = RecordingStreamBuilder::new(APP_ID)
        .recording_id(recording_id)
        .with_blueprint(blueprint)
        .save(pending.write_path())
        .map_err(std::io::Error::other)?;
    Ok(FileOut { stream, pending })
}

impl FileOut {
    /// The name the file is written under when complete.
    pub fn path(&self) -> &Path {
        self.pending.path()
    }

    /// Ends the stream (the footer is written when the last handle drops), checks that the file
    /// decodes to the end, and gives it its final name. On failure nothing is left.
    pub fn finish(self) -> Result<PathBuf, String> {
        let Self { stream, pending } = self;
        stream.flush_blocking().map_err(|e| e.to_string())?;
        drop(stream);
        if pending.is_regular() {
            verify_rrd(pending.write_path())?;
        }
        pending.commit().map_err(|e| e.to_string())
    }
}

/// Something to send to the live viewer, run on the live stream's own thread.
pub type Job = Box<dyn FnOnce(&RecordingStream) -> RecordingStreamResult<()> + Send>;

/// The live viewer connection: a thread that owns the stream, and the queue to it.
pub struct LiveOut {
    queue: Option<SyncSender<Job>>,
    /// Jobs the thread has finished.
    taken: Arc<AtomicU64>,
    sent: u64,
    /// When `taken` last moved (or the first job of a backlog was queued).
    last_progress: (u64, Instant),
    done: Receiver<bool>,
    pub url: String,
}

impl LiveOut {
    fn start(stream: RecordingStream, addr: SocketAddr, url: String) -> Self {
        let (queue, jobs) = mpsc::sync_channel::<Job>(QUEUE);
        let (report, done) = mpsc::channel();
        let taken = Arc::new(AtomicU64::new(0));
        let counter = taken.clone();
        let spawned = std::thread::Builder::new()
            .name("live-viewer".into())
            .spawn(move || {
                for (k, job) in jobs.iter().enumerate() {
                    let _ = job(&stream);
                    counter.fetch_add(1, Ordering::Relaxed);
                    if k % 16 == 15 && !listening(&addr, Duration::from_millis(200)) {
                        std::mem::forget(stream);
                        let _ = report.send(false);
                        return;
                    }
                }
                let ok = listening(&addr, Duration::from_millis(200))
                    && stream.flush_with_timeout(CLOSE_TIMEOUT).is_ok();
                if ok {
                    drop(stream);
                } else {
                    std::mem::forget(stream);
                }
                let _ = report.send(ok);
            });
        Self {
            queue: spawned.is_ok().then_some(queue),
            taken,
            sent: 0,
            last_progress: (0, Instant::now()),
            done,
            url,
        }
    }

    /// Queues a job without ever waiting. Returns a notice, once, when the live view is
    /// dropped because the viewer went away or does not keep up.
    pub fn send(&mut self, job: Job) -> Option<String> {
        let queue = self.queue.as_ref()?;
        let taken = self.taken.load(Ordering::Relaxed);
        if taken != self.last_progress.0 || taken == self.sent {
            self.last_progress = (taken, Instant::now());
        }
        let stalled = self.last_progress.1.elapsed() > STALL;
        let why = match queue.try_send(job) {
            Ok(()) if !stalled => {
                self.sent += 1;
                return None;
            }
            Ok(()) | Err(TrySendError::Full(_)) => format!(
                "the viewer at {} stopped taking data ({} messages waiting); live view \
                 dropped, the run goes on, recorded to file",
                self.url,
                self.sent + 1 - taken
            ),
            Err(TrySendError::Disconnected(_)) => format!(
                "the viewer at {} went away; the run goes on, recorded to file",
                self.url
            ),
        };
        self.queue = None;
        Some(why)
    }

    /// True while the live view is on.
    pub fn is_on(&self) -> bool {
        self.queue.is_some()
    }

    /// Ends the stream: waits a bounded time for the viewer to take the last data. False if it
    /// did not (the stream is then abandoned to its thread).
    pub fn close(mut self) -> bool {
        if self.queue.take().is_none() {
            return false;
        }
        self.done
            .recv_timeout(CLOSE_TIMEOUT + Duration::from_secs(1))
            .unwrap_or(false)
    }
}

fn listening(addr: &SocketAddr, timeout: Duration) -> bool {
    TcpStream::connect_timeout(addr, timeout).is_ok()
}

/// Checks that a recording is complete: its stream footer is in place (it is written last)
/// and every message decodes. Returns the number of messages.
pub fn verify_rrd(path: &Path) -> Result<usize, String> {
    use rerun::external::re_log_encoding::{Decodable as _, StreamFooter};
    let bytes =
        std::fs::read(path).map_err(|e| format!("cannot reopen {}: {e}", path.display()))?;
    let n = StreamFooter::ENCODED_SIZE_BYTES;
    let footer = (bytes.len() >= n)
        .then(|| StreamFooter::from_rrd_bytes(&bytes[bytes.len() - n..]).ok())
        .flatten();
    if footer.is_none_or(|f| f.entries.is_empty()) {
        return Err(format!(
            "{} has no footer: the recording was cut short",
            path.display()
        ));
    }
    drop(bytes);
    let file = File::open(path).map_err(|e| format!("cannot reopen {}: {e}", path.display()))?;
    let mut n = 0;
    for msg in rerun::external::re_log_encoding::DecoderApp::decode_lazy(BufReader::new(file)) {
        let _msg =
            msg.map_err(|e| format!("{} is not a complete recording: {e}", path.display()))?;
        n += 1;
    }
    if n == 0 {
        return Err(format!("{} holds no messages", path.display()));
    }
    Ok(n)
}

/// Starts a viewer (`rerun` on PATH) unless one already listens on the default port, and waits
/// at most [`SPAWN_TIMEOUT`] for it to listen; one that does not is stopped.
fn spawn_viewer() -> Result<String, String> {
    let url = format!("rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy");
    let addr = SocketAddr::from(([127, 0, 0, 1], DEFAULT_PORT));
    if listening(&addr, Duration::from_millis(300)) {
        return Ok(url);
    }
    use std::os::unix::process::CommandExt;
    let mut child = Command::new("rerun")
        .arg(format!("--port={DEFAULT_PORT}"))
        .arg("--expect-data-soon")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .process_group(0)
        .spawn()
        .map_err(|e| {
            format!(
                "could not start the viewer `rerun` ({e}); install it with `pip install \
                 rerun-sdk==0.36.3`"
            )
        })?;
    let started = Instant::now();
    loop {
        if listening(&addr, Duration::from_millis(300)) {
            return Ok(url);
        }
        if let Ok(Some(status)) = child.try_wait() {
            return Err(format!("the viewer exited at start ({status})"));
        }
        if started.elapsed() > SPAWN_TIMEOUT {
            // The whole group this call created.
            let _ = rustix::process::kill_process_group(
                rustix::process::Pid::from_child(&child),
                rustix::process::Signal::KILL,
            );
            let _ = child.wait();
            return Err(format!(
                "the viewer did not listen on port {DEFAULT_PORT} within {} s and was stopped",
                SPAWN_TIMEOUT.as_secs()
            ));
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Connects to a live viewer, or says why not (the run goes on without it).
pub fn open_live(
    live: &Live,
    recording_id: &str,
    blueprint: impl FnOnce() -> Blueprint,
) -> Result<Option<LiveOut>, String> {
    let url = match live {
        Live::None => return Ok(None),
        Live::Connect(url) => url.clone(),
        Live::Spawn => spawn_viewer()?,
    };
    let addr = viewer_address(&url)?;
    if !listening(&addr, Duration::from_millis(300)) {
        return Err(format!("no viewer is listening at {url}"));
    }
    let stream = RecordingStreamBuilder::new(APP_ID)
        .recording_id(recording_id)
        .with_blueprint(blueprint())
        .connect_grpc_opts(url.clone())
        .map_err(|e| format!("cannot stream to {url}: {e}"))?;
    Ok(Some(LiveOut::start(stream, addr, url)))
}
