//! The contract this library was built with (`hil contract --json`'s), for a binding
//! that builds its structs from a contract to check it builds them from this one.

use std::ffi::{CString, c_char};
use std::sync::OnceLock;

/// The contract of this library as JSON (what `hil contract --json` prints for the same
/// build): a NUL-terminated string owned by the library, valid for the life of the
/// process. Never null.
#[unsafe(no_mangle)]
pub extern "C" fn hil_contract_json() -> *const c_char {
    static JSON: OnceLock<CString> = OnceLock::new();
    std::panic::catch_unwind(|| {
        JSON.get_or_init(|| {
            let text = serde_json::to_string(&ipc_types::layout::contract()).unwrap_or_default();
            CString::new(text).unwrap_or_default()
        })
        .as_ptr()
    })
    .unwrap_or(c"".as_ptr())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CStr;

    #[test]
    fn the_json_is_the_contract_of_this_build() {
        // SAFETY: never null, NUL-terminated, lives for the process.
        let text = unsafe { CStr::from_ptr(hil_contract_json()) }
            .to_str()
            .unwrap();
        let parsed: serde_json::Value = serde_json::from_str(text).unwrap();
        assert_eq!(
            parsed,
            serde_json::to_value(ipc_types::layout::contract()).unwrap()
        );
        assert_eq!(parsed["contract_version"], ipc_types::CONTRACT_VERSION);
    }
}
