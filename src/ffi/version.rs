//! Library and ABI versions.

use std::ffi::c_char;

/// The ABI version: bumped on any change to a signature, struct layout or enum value.
/// While the crate is 0.x it follows the crate's minor version.
pub const ABI_VERSION: u32 = 1;

const VERSION_NUL: &str = concat!(env!("CARGO_PKG_VERSION"), "\0");

/// The library's release version, e.g. "0.1.0" (static, NUL-terminated).
#[unsafe(no_mangle)]
pub extern "C" fn pf_version_string() -> *const c_char {
    VERSION_NUL.as_ptr().cast()
}

/// The ABI version of the loaded library; compare it with `PF_ABI_VERSION` from the header.
#[unsafe(no_mangle)]
pub extern "C" fn pf_abi_version() -> u32 {
    ABI_VERSION
}
