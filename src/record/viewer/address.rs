//! Where a live viewer is: the URL forms a viewer listens on, and how to reach one. Kept apart
//! from the Rerun SDK so that the command line reads them in every build.

use std::net::{SocketAddr, ToSocketAddrs};
use std::time::Duration;

/// The address a viewer listens on by default.
pub const DEFAULT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";
/// How long a spawned viewer may take to listen.
pub const SPAWN_TIMEOUT: Duration = Duration::from_secs(10);

/// Where to stream besides the file.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Live {
    #[default]
    /// Only the file.
    None,
    /// Start a viewer (`rerun` on PATH) and stream to it.
    Spawn,
    /// Stream to a viewer already running at this URL.
    Connect(String),
}

/// The socket address of a viewer URL such as `rerun+http://127.0.0.1:9876/proxy`, or why it
/// is not one.
pub fn viewer_address(url: &str) -> Result<SocketAddr, String> {
    let rest = ["rerun+http://", "rerun+https://", "rerun://"]
        .iter()
        .find_map(|s| url.strip_prefix(s))
        .ok_or_else(|| format!("{url:?} is not a viewer URL; expected one like {DEFAULT_URL}"))?;
    let host_port = rest.split('/').next().unwrap_or_default();
    let (_, port) = host_port
        .rsplit_once(':')
        .ok_or_else(|| format!("{url:?} names no port; expected one like {DEFAULT_URL}"))?;
    port.parse::<u16>()
        .map_err(|_| format!("{url:?}: the port {port:?} is not a number from 0 to 65535"))?;
    host_port
        .to_socket_addrs()
        .ok()
        .and_then(|mut a| a.next())
        .ok_or_else(|| format!("{url:?}: cannot resolve the host of {host_port:?}"))
}
