//! A file that fails as a full disk does once it holds a given number of bytes, so that
//! what a run does when its disk fills is testable without root (a small tmpfs needs
//! it to be mounted). The monitor wraps its recording in one when
//! [`WRITE_LIMIT_ENV`] is set.

use std::io::{self, Write};

/// Bytes a monitor's recording segment may hold before its writes fail with `ENOSPC`.
pub const WRITE_LIMIT_ENV: &str = "HIL_RECORDING_WRITE_LIMIT";

/// `inner` taking `room` more bytes, then refusing every write with `ENOSPC`.
pub struct WriteLimit<W> {
    inner: W,
    room: u64,
}

impl<W: Write> WriteLimit<W> {
    pub fn new(inner: W, room: u64) -> Self {
        WriteLimit { inner, room }
    }
}

impl<W: Write> Write for WriteLimit<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        if self.room == 0 && !buf.is_empty() {
            return Err(io::Error::from_raw_os_error(libc::ENOSPC));
        }
        let n = buf
            .len()
            .min(usize::try_from(self.room).unwrap_or(usize::MAX));
        let written = self.inner.write(&buf[..n])?;
        self.room -= written as u64;
        Ok(written)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

/// The limit [`WRITE_LIMIT_ENV`] sets, if it is set: an error names the variable.
pub fn write_limit_from_env() -> Result<Option<u64>, String> {
    let Some(value) = std::env::var_os(WRITE_LIMIT_ENV) else {
        return Ok(None);
    };
    let text = value.to_string_lossy();
    text.trim()
        .parse()
        .map(Some)
        .map_err(|_| format!("{WRITE_LIMIT_ENV}={text}: not a number of bytes (a whole number)"))
}
