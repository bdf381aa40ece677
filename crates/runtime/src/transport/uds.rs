//! A Unix-domain socket carrying the messages' own bytes: a `SOCK_STREAM` of
//! fixed-size frames, each one `State` or `Torque` exactly as it lies in memory. A
//! baseline to compare the shared-memory transport with, under the very same nodes and
//! schedules. Only the loop's two messages travel; truth and events stay with the plant.

use super::{ControllerPort, PlantPort, stamp};
use crate::clock::now_ns;
use crate::node::{Answer, AnswerWait, ControllerReply};
use crate::wait::WaitOutcome;
use anyhow::{Context, Result, bail};
use ipc_types::MAX_DOF;
use ipc_types::messages::{Event, State, Torque, Truth};
use std::io::{ErrorKind, Read, Write};
use std::os::fd::{AsRawFd, RawFd};
use std::os::unix::net::UnixStream;

/// Messages whose memory may be sent as bytes and overwritten with received bytes.
///
/// # Safety
/// Implement only for `#[repr(C)]` structs made of `u64`, `f64`, `u32` and arrays of
/// them, laid out without padding: then every byte is initialised (so viewing the value
/// as `&[u8]` is sound) and every bit pattern is a valid value (so writing any received
/// bytes into it is sound). The sizes are asserted below.
pub unsafe trait Plain: Copy {}
// SAFETY: State is repr(C): u64, u64, f64, u32, u32, [f64; 7], [f64; 7]; no padding.
unsafe impl Plain for State {}
// SAFETY: Torque is repr(C): u64, u64, u64, u64, u32, u32, [f64; 7]; no padding.
unsafe impl Plain for Torque {}
// The field sizes add up to the struct sizes, so there is no padding byte anywhere.
const _: () = assert!(std::mem::size_of::<State>() == 3 * 8 + 2 * 4 + 2 * 8 * MAX_DOF);
const _: () = assert!(std::mem::size_of::<Torque>() == 4 * 8 + 2 * 4 + 8 * MAX_DOF);

fn bytes_of<T: Plain>(value: &T) -> &[u8] {
    // SAFETY: `Plain` guarantees every byte of `T` is initialised.
    unsafe { std::slice::from_raw_parts(value as *const T as *const u8, size_of::<T>()) }
}

pub fn write_frame<T: Plain>(stream: &mut UnixStream, value: &T) -> std::io::Result<()> {
    stream.write_all(bytes_of(value))
}

pub fn read_frame<T: Plain>(stream: &mut UnixStream) -> std::io::Result<T> {
    // SAFETY: `Plain` guarantees all-zero, and any bytes read, are valid values of `T`.
    let mut value: T = unsafe { std::mem::zeroed() };
    let bytes =
        unsafe { std::slice::from_raw_parts_mut(&mut value as *mut T as *mut u8, size_of::<T>()) };
    stream.read_exact(bytes)?;
    Ok(value)
}

/// Waits until `fd` is readable or `deadline_ns` passes (`ppoll`: nanosecond timeout,
/// not `poll`'s milliseconds, which would be the whole period at 1 kHz). True when
/// readable (or hung up: the read then reports it). Past the deadline it still looks
/// once without waiting, as the shared-memory wait polls before it checks the deadline.
pub fn readable_before(fd: RawFd, deadline_ns: u64) -> Result<bool> {
    loop {
        let left = deadline_ns.saturating_sub(now_ns());
        let timeout = libc::timespec {
            tv_sec: (left / 1_000_000_000) as libc::time_t,
            tv_nsec: (left % 1_000_000_000) as libc::c_long,
        };
        let mut pfd = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask.
        let rc = unsafe { libc::ppoll(&mut pfd, 1, &timeout, std::ptr::null()) };
        match rc {
            0 => return Ok(false),
            r if r > 0 => return Ok(true),
            _ => {
                let e = std::io::Error::last_os_error();
                if e.kind() != ErrorKind::Interrupted {
                    bail!("ppoll on the socket failed: {e}");
                }
                if crate::termination::requested() {
                    return Ok(false);
                }
            }
        }
    }
}

/// The plant's end of the socket.
pub struct UdsPlantPort {
    pub stream: UnixStream,
}

impl PlantPort for UdsPlantPort {
    fn send_state(&mut self, state: State) -> Result<()> {
        write_frame(&mut self.stream, &state).context("the controller is gone")
    }

    fn wait_answer(&mut self, mut wait: AnswerWait<'_>) -> Result<WaitOutcome<Answer>> {
        let fd = self.stream.as_raw_fd();
        while readable_before(fd, wait.until_ns)? {
            let torque: Torque = match read_frame(&mut self.stream) {
                Ok(torque) => torque,
                Err(e) if e.kind() == ErrorKind::UnexpectedEof => {
                    return Ok(WaitOutcome::PeerClosed);
                }
                Err(e) => return Err(e).context("reading a torque"),
            };
            if let Some(answer) = wait.offer_received(torque) {
                return Ok(WaitOutcome::Ready(answer));
            }
        }
        if crate::termination::requested() {
            return Ok(WaitOutcome::Interrupted);
        }
        Ok(WaitOutcome::TimedOut)
    }

    fn send_truth(&mut self, _truth: &Truth) -> Result<()> {
        Ok(())
    }

    fn send_event(&mut self, _event: &Event) -> Result<()> {
        Ok(())
    }
}

/// The controller's end of the socket.
pub struct UdsControllerPort {
    pub stream: UnixStream,
}

impl ControllerPort for UdsControllerPort {
    fn wait_state_warming(
        &mut self,
        _expected_ns: Option<u64>,
        until_ns: u64,
        _warm: &mut dyn FnMut(),
    ) -> Result<WaitOutcome<(State, u64)>> {
        if !readable_before(self.stream.as_raw_fd(), until_ns)? {
            return Ok(if crate::termination::requested() {
                WaitOutcome::Interrupted
            } else {
                WaitOutcome::TimedOut
            });
        }
        match read_frame::<State>(&mut self.stream) {
            Ok(state) => Ok(WaitOutcome::Ready((state, now_ns()))),
            Err(e) if e.kind() == ErrorKind::UnexpectedEof => Ok(WaitOutcome::PeerClosed),
            Err(e) => Err(e).context("reading a state"),
        }
    }

    fn send_answer(&mut self, answered: &mut ControllerReply) -> Result<()> {
        stamp(answered, now_ns());
        write_frame(&mut self.stream, &answered.torque).context("the plant is gone")
    }
}
