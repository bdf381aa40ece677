//! What every entry point returns, and the message behind it: an `int` status
//! ([`HilStatus`]: 0 ok, negative otherwise) and the calling thread's last message
//! (`hil_last_error`). Every entry point runs inside [`guard`], so a panic in the
//! library becomes [`HilStatus::HIL_PANIC`] instead of unwinding into C.

use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// The status every `hil_*` function returns, as an `int`. The waits' outcomes other
/// than a state come first; the errors are -10 and below.
#[repr(C)]
#[allow(non_camel_case_types)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HilStatus {
    /// Done (a wait: `*out` holds the next state).
    HIL_OK = 0,
    /// The plant announced the end of the run: close the controller (goodbye) and exit 0.
    HIL_END_OF_RUN = -1,
    /// The plant's process died, ended without ending the run, or stayed silent past
    /// the plant timeout (a `plant_lost` event was sent): close and exit.
    HIL_PLANT_LOST = -2,
    /// No state within the wait's timeout, or none from any plant within the start-up
    /// timeout (the message says which).
    HIL_TIMEOUT = -3,
    /// SIGINT, SIGTERM or SIGHUP arrived: close and exit.
    HIL_INTERRUPTED = -4,
    /// A null pointer, a bad string or a number out of range.
    HIL_INVALID_ARGUMENT = -10,
    /// The environment `hil run` gives a controller lacks a variable, or one is invalid.
    HIL_ENVIRONMENT = -11,
    /// The scenario does not load, or lacks what was asked of it.
    HIL_SCENARIO = -12,
    /// The run's shared memory refused: a service, a port, a live controller already.
    HIL_TRANSPORT = -13,
    /// A call out of order (a send with no state to answer, a second send).
    HIL_ORDER = -14,
    /// A defect of the library (it panicked); the handle should not be used again.
    HIL_PANIC = -15,
    /// A robot callback returned non-zero, or measured a state that is not finite: the
    /// plant stopped the run there.
    HIL_ROBOT = -16,
}

/// A failed call: its status and message.
#[derive(Debug)]
pub(crate) struct Failure {
    pub status: HilStatus,
    pub message: Message,
}

/// A message of a failure: the waits' outcomes have fixed ones, so a loop that times
/// out on purpose allocates nothing.
#[derive(Debug)]
pub(crate) enum Message {
    Fixed(&'static CStr),
    Text(String),
}

impl Failure {
    pub fn new(status: HilStatus, message: impl Into<String>) -> Failure {
        Failure {
            status,
            message: Message::Text(message.into()),
        }
    }

    pub fn fixed(status: HilStatus, message: &'static CStr) -> Failure {
        Failure {
            status,
            message: Message::Fixed(message),
        }
    }
}

/// Turns any error into a [`Failure`] of one status, its message on one line.
pub(crate) trait OrStatus<T> {
    fn or_status(self, status: HilStatus) -> Result<T, Failure>;
}

impl<T> OrStatus<T> for anyhow::Result<T> {
    fn or_status(self, status: HilStatus) -> Result<T, Failure> {
        self.map_err(|e| Failure::new(status, format!("{e:#}").replace('\n', " ")))
    }
}

impl<T> OrStatus<T> for Result<T, String> {
    fn or_status(self, status: HilStatus) -> Result<T, Failure> {
        self.map_err(|e| Failure::new(status, e))
    }
}

enum LastError {
    None,
    Fixed(&'static CStr),
    Text(CString),
}

thread_local! {
    static LAST_ERROR: RefCell<LastError> = const { RefCell::new(LastError::None) };
}

fn remember(message: Message) {
    let last = match message {
        Message::Fixed(text) => LastError::Fixed(text),
        // A message holding a NUL is cut there rather than lost.
        Message::Text(text) => {
            let cut = text.split('\0').next().unwrap_or_default().to_string();
            LastError::Text(CString::new(cut).unwrap_or_default())
        }
    };
    LAST_ERROR.with(|cell| *cell.borrow_mut() = last);
}

/// Runs an entry point's body: its status as an `int`, its failure's message kept for
/// `hil_last_error`, a panic caught and reported as [`HilStatus::HIL_PANIC`].
pub(crate) fn guard(body: impl FnOnce() -> Result<(), Failure>) -> c_int {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => HilStatus::HIL_OK as c_int,
        Ok(Err(failure)) => {
            remember(failure.message);
            failure.status as c_int
        }
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".to_string());
            remember(Message::Text(format!("hil_client: internal error: {what}")));
            HilStatus::HIL_PANIC as c_int
        }
    }
}

/// The message of the last call on this thread that did not return `HIL_OK` (`""` if
/// none): valid until the next such call on this thread. Never null; the library owns it.
#[unsafe(no_mangle)]
pub extern "C" fn hil_last_error() -> *const c_char {
    catch_unwind(|| {
        LAST_ERROR.with(|cell| match &*cell.borrow() {
            LastError::None => c"".as_ptr(),
            LastError::Fixed(text) => text.as_ptr(),
            LastError::Text(text) => text.as_ptr(),
        })
    })
    .unwrap_or(c"".as_ptr())
}

/// A pointer argument that must not be null, as a failure naming it.
pub(crate) fn non_null<T>(pointer: *const T, name: &str) -> Result<(), Failure> {
    if pointer.is_null() {
        Err(Failure::new(
            HilStatus::HIL_INVALID_ARGUMENT,
            format!("`{name}` is NULL"),
        ))
    } else {
        Ok(())
    }
}

/// A C string argument as UTF-8, or `None` when null.
///
/// # Safety
/// `text` is null or a NUL-terminated string valid for the call.
pub(crate) unsafe fn optional_str<'a>(
    text: *const c_char,
    name: &str,
) -> Result<Option<&'a str>, Failure> {
    if text.is_null() {
        return Ok(None);
    }
    // SAFETY: the caller's contract: a NUL-terminated string valid for the call.
    let text = unsafe { CStr::from_ptr(text) };
    text.to_str().map(Some).map_err(|_| {
        Failure::new(
            HilStatus::HIL_INVALID_ARGUMENT,
            format!("`{name}` is not UTF-8"),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn last() -> String {
        // SAFETY: hil_last_error returns a NUL-terminated string, never null.
        unsafe { CStr::from_ptr(hil_last_error()) }
            .to_string_lossy()
            .into_owned()
    }

    #[test]
    fn a_failure_and_a_panic_become_codes_with_their_messages() {
        assert_eq!(guard(|| Ok(())), 0);
        let code = guard(|| Err(Failure::new(HilStatus::HIL_SCENARIO, "`x`: bad")));
        assert_eq!(
            (code, last()),
            (HilStatus::HIL_SCENARIO as c_int, "`x`: bad".into())
        );
        let code = guard(|| Err(Failure::fixed(HilStatus::HIL_TIMEOUT, c"no state")));
        assert_eq!((code, last()), (-3, "no state".to_string()));
        let code = guard(|| panic!("boom {}", 1));
        assert_eq!(code, HilStatus::HIL_PANIC as c_int);
        assert_eq!(last(), "hil_client: internal error: boom 1");
        // A success leaves the last message alone.
        assert_eq!(guard(|| Ok(())), 0);
        assert_eq!(last(), "hil_client: internal error: boom 1");
    }
}
