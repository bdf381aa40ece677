//! The Unix-domain-socket baseline: a ping-pong of the same messages with blocking reads
//! (one `write` and one `read` per hop), framed as the socket transport frames them
//! (`runtime::transport::uds`). The control loop over this transport is in
//! [`crate::loops`].
//!
//! The socket lives in a private directory (`$TMPDIR/hil-bench-uds-<pid>-<k>`, mode 0700),
//! removed at the end, also on error.

use crate::peer::{PathPeerArgs, PeerRole, Rounds};
use crate::{
    Conditions, LatencyResult, Peer, bench_state, bench_torque, peer_setup, signal_ready,
    time_round_trips, unique_name, wait_for_parent_to_finish, warmup_rounds,
};
use anyhow::{Context, Result, bail};
use ipc_types::messages::State;
use runtime::transport::uds::{read_frame, write_frame};
use std::os::unix::fs::DirBuilderExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};

/// Socket directories of this baseline are `$TMPDIR/<DIR_PREFIX><pid>-<k>`.
pub const DIR_PREFIX: &str = "hil-bench-uds-";

/// The private socket directory, removed with everything in it on drop.
pub struct SocketDir {
    dir: PathBuf,
}

impl SocketDir {
    pub fn create() -> Result<SocketDir> {
        let dir = std::env::temp_dir().join(unique_name(DIR_PREFIX));
        std::fs::DirBuilder::new()
            .mode(0o700)
            .create(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let socket_dir = SocketDir { dir };
        // sun_path holds 108 bytes with the terminating NUL.
        if socket_dir.socket().as_os_str().len() >= 108 {
            bail!(
                "socket path {} is too long for a Unix socket; set TMPDIR to a shorter directory",
                socket_dir.socket().display()
            );
        }
        Ok(socket_dir)
    }

    pub fn socket(&self) -> PathBuf {
        self.dir.join("s")
    }
}

impl Drop for SocketDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Accepts the peer's connection, which it made before saying ready (so this never waits).
pub fn accept_peer(listener: &UnixListener) -> Result<UnixStream> {
    listener.set_nonblocking(true)?;
    let (stream, _) = listener
        .accept()
        .context("the peer said ready but has not connected")?;
    stream.set_nonblocking(false)?;
    Ok(stream)
}

// ---------------------------------------------------------------------------------------
// Ping-pong.

/// Round-trip latency of `n` state/torque ping-pongs over a Unix socket with blocking
/// reads, after [`warmup_rounds`]`(n)` unrecorded ones.
pub fn measure(n: usize) -> Result<LatencyResult> {
    let dir = SocketDir::create()?;
    let listener = UnixListener::bind(dir.socket())?;
    let conditions = Conditions::apply();
    let mut peer = Peer::spawn(&PeerRole::Uds(PathPeerArgs {
        path: dir.socket(),
        rounds: Rounds::on_peer_cpu(n),
    }))?;
    let report = peer.wait_ready()?;
    let mut stream = accept_peer(&listener)?;
    stream.set_read_timeout(Some(crate::PEER_TIMEOUT))?;

    let timing = time_round_trips(n, |i| {
        write_frame(&mut stream, &bench_state(i))?;
        read_frame(&mut stream).with_context(|| format!("the socket peer did not answer round {i}"))
    })?;
    drop(stream);
    peer.finish()?;
    Ok(conditions.ping_pong(
        "uds",
        &timing,
        &report,
        n,
        "AF_UNIX SOCK_STREAM, fixed frames of the State (144 B) and Torque (88 B) bytes, \
         one write and one blocking read per hop",
    ))
}

/// The ping-pong peer: answer every state with its torque.
pub(crate) fn peer(path: &Path, n: usize, cpu: usize) -> Result<()> {
    let report = peer_setup(cpu);
    let mut stream = UnixStream::connect(path)
        .with_context(|| format!("cannot connect to {}", path.display()))?;
    stream.set_read_timeout(Some(crate::PEER_TIMEOUT))?;
    signal_ready(&report)?;
    for i in 1..=(warmup_rounds(n) + n) as u64 {
        let state: State =
            read_frame(&mut stream).with_context(|| format!("no state for round {i}"))?;
        write_frame(&mut stream, &bench_torque(&state))?;
    }
    wait_for_parent_to_finish();
    Ok(())
}
