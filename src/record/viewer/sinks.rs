//! Where a recording goes: a file (complete or absent, never half-written under its name) and
//! optionally a live viewer, which may be missing or die without hanging the run.
//!
//! A gRPC stream to a viewer that does not listen accepts data silently and then blocks
//! forever when dropped, so the live stream is separate from the file stream, the viewer's
//! port is probed before connecting and while running, and a stream whose viewer went away is
//! abandoned rather than dropped.

use std::fs::File;
use std::io::BufReader;
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::path::{Path, PathBuf};
use std::time::Duration;

use rerun::blueprint::Blueprint;
use rerun::{RecordingStream, RecordingStreamBuilder};

/// The address a viewer listens on by default.
pub const DEFAULT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";
const APP_ID: &str = "cubli";

/// Where to stream besides the file.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Live {
    #[default]
    None,
    /// Start a viewer (`rerun` on PATH) and stream to it.
    Spawn,
    /// Stream to a viewer already running at this URL.
    Connect(String),
}

/// The file being written: under `<name>.partial` until it is complete and verified.
pub struct FileOut {
    pub stream: RecordingStream,
    pub path: PathBuf,
    partial: PathBuf,
}

/// A live viewer connection.
pub struct LiveOut {
    pub stream: RecordingStream,
    addr: SocketAddr,
    pub url: String,
}

impl LiveOut {
    /// True while the viewer still accepts connections.
    pub fn alive(&self) -> bool {
        TcpStream::connect_timeout(&self.addr, Duration::from_millis(200)).is_ok()
    }

    /// Flushes with a timeout; a stream that cannot flush is abandoned (never dropped, which
    /// would block), so the process can still end.
    pub fn close(self) -> bool {
        let ok = self.alive()
            && self
                .stream
                .flush_with_timeout(Duration::from_secs(3))
                .is_ok();
        if ok {
            drop(self.stream);
        } else {
            std::mem::forget(self.stream);
        }
        ok
    }

    /// Abandons the stream without flushing (its viewer went away).
    pub fn abandon(self) {
        std::mem::forget(self.stream);
    }
}

/// The partial path next to `path`.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

/// Opens the file stream, failing early (before any run) if the file cannot be created.
pub fn open_file(
    path: &Path,
    recording_id: &str,
    blueprint: Blueprint,
) -> Result<FileOut, std::io::Error> {
    let partial = partial_path(path);
    File::create(&partial)?;
    let stream = RecordingStreamBuilder::new(APP_ID)
        .recording_id(recording_id)
        .with_blueprint(blueprint)
        .save(&partial)
        .map_err(std::io::Error::other)?;
    Ok(FileOut {
        stream,
        path: path.to_path_buf(),
        partial,
    })
}

impl FileOut {
    /// Ends the stream (the footer is written when the last handle drops), checks that the file
    /// decodes to the end, and gives it its final name. On failure the partial file is removed.
    pub fn finish(self) -> Result<PathBuf, String> {
        let flushed = self.stream.flush_blocking();
        drop(self.stream);
        let verified = flushed
            .map_err(|e| e.to_string())
            .and_then(|_| verify_rrd(&self.partial).map(|_| ()))
            .and_then(|_| std::fs::rename(&self.partial, &self.path).map_err(|e| e.to_string()));
        match verified {
            Ok(()) => Ok(self.path),
            Err(e) => {
                let _ = std::fs::remove_file(&self.partial);
                Err(e)
            }
        }
    }

    /// Ends the stream and removes the partial file (a run that produced nothing to keep).
    pub fn discard(self) {
        drop(self.stream);
        let _ = std::fs::remove_file(&self.partial);
    }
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

/// host:port of a viewer URL such as `rerun+http://127.0.0.1:9876/proxy`.
fn socket_of(url: &str) -> Option<SocketAddr> {
    let rest = url.split("://").nth(1).unwrap_or(url);
    let host_port = rest.split('/').next()?;
    host_port.to_socket_addrs().ok()?.next()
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
        Live::Spawn => {
            let info = rerun::spawn(&rerun::SpawnOptions::default()).map_err(|e| {
                format!(
                    "could not start the viewer ({e}); install it with `pip install \
                     rerun-sdk==0.36.3`"
                )
            })?;
            format!("rerun+http://127.0.0.1:{}/proxy", info.port)
        }
    };
    let addr = socket_of(&url).ok_or_else(|| format!("cannot read a host and port in {url:?}"))?;
    // A freshly spawned viewer takes a moment to listen.
    let attempts = if matches!(live, Live::Spawn) { 30 } else { 1 };
    let listening = (0..attempts).any(|k| {
        if k > 0 {
            std::thread::sleep(Duration::from_millis(100));
        }
        TcpStream::connect_timeout(&addr, Duration::from_millis(300)).is_ok()
    });
    if !listening {
        return Err(format!("no viewer is listening at {url}"));
    }
    let stream = RecordingStreamBuilder::new(APP_ID)
        .recording_id(recording_id)
        .with_blueprint(blueprint())
        .connect_grpc_opts(url.clone())
        .map_err(|e| format!("cannot stream to {url}: {e}"))?;
    Ok(Some(LiveOut { stream, addr, url }))
}
