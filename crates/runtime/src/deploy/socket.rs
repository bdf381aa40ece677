//! How the plant and the controller processes of a `uds` run meet: the plant listens on
//! the run's socket path, the controller connects; the path is unlinked as soon as the
//! connection is made, so no run leaves its socket behind.

use anyhow::{Context, Result, bail};
use std::io::ErrorKind;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The socket path of run `run_id` (run ids are short and of a safe alphabet).
pub fn socket_path(run_id: &str) -> PathBuf {
    std::env::temp_dir().join(format!("hil-{run_id}.sock"))
}

/// The plant's listening socket. A file left at the path by a plant that died is
/// replaced (the caller has checked that no live plant holds the run).
pub(crate) fn listen(run_id: &str) -> Result<UnixListener> {
    let path = socket_path(run_id);
    let _ = std::fs::remove_file(&path);
    let listener = UnixListener::bind(&path)
        .with_context(|| format!("cannot listen on {}", path.display()))?;
    listener.set_nonblocking(true)?;
    Ok(listener)
}

/// Polls `listener` for the controller's connection until `timeout`; then unlinks the
/// path. `ready` is polled too (the caller's other start-up condition).
pub(crate) fn accept(
    run_id: &str,
    listener: &UnixListener,
    timeout: Duration,
) -> Result<UnixStream> {
    let path = socket_path(run_id);
    let start = Instant::now();
    let accepted = loop {
        match listener.accept() {
            Ok((stream, _)) => break Ok(stream),
            Err(e) if e.kind() == ErrorKind::WouldBlock => {}
            Err(e) => break Err(e).context("accepting the controller's connection"),
        }
        if crate::termination::requested() {
            break Err(anyhow::anyhow!(
                "interrupted while waiting for the controller's socket"
            ));
        }
        if start.elapsed() > timeout {
            let _ = std::fs::remove_file(&path);
            bail!(
                "timed out after {:.1} s waiting for the controller on {}",
                timeout.as_secs_f64(),
                path.display()
            );
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let _ = std::fs::remove_file(&path);
    let stream = accepted?;
    stream.set_nonblocking(false)?;
    Ok(stream)
}

/// The controller's connection to the plant's socket, retried until `timeout` (the
/// plant may not listen yet).
pub(crate) fn connect(run_id: &str, timeout: Duration) -> Result<UnixStream> {
    let path = socket_path(run_id);
    let start = Instant::now();
    loop {
        match UnixStream::connect(&path) {
            Ok(stream) => return Ok(stream),
            Err(e) if start.elapsed() > timeout => {
                return Err(e).with_context(|| {
                    format!(
                        "no plant listening on {} within {:.1} s",
                        path.display(),
                        timeout.as_secs_f64()
                    )
                });
            }
            Err(_) if crate::termination::requested() => {
                bail!("interrupted while connecting to the plant's socket")
            }
            Err(_) => std::thread::sleep(Duration::from_millis(2)),
        }
    }
}
