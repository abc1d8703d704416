//! The thread-local message of the last failing call on this thread.

use std::cell::RefCell;
use std::ffi::{CString, c_char};

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// Sets this thread's message (interior NULs stripped).
pub(crate) fn set(message: &str) {
    let clean: Vec<u8> = message.bytes().filter(|&b| b != 0).collect();
    let c = CString::new(clean).unwrap_or_default();
    LAST_ERROR.with(|cell| *cell.borrow_mut() = c);
}

/// Clears this thread's message.
pub(crate) fn clear() {
    LAST_ERROR.with(|cell| *cell.borrow_mut() = CString::default());
}

/// The message of the last failing `pf_` call on this thread, as NUL-terminated UTF-8; an
/// empty string when the last call succeeded. Valid until the next `pf_` call on this thread.
#[unsafe(no_mangle)]
pub extern "C" fn pf_last_error_message() -> *const c_char {
    LAST_ERROR.with(|cell| cell.borrow().as_ptr())
}
