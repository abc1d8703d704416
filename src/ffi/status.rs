//! `pf_status`: every fallible C function returns one. Values are explicit and never renumbered.

use crate::error::Error;

/// Status codes, in groups: 1–99 API misuse, 100–199 data, 200–299 I/O, 900+ internal.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum pf_status {
    /// Success.
    Ok = 0,
    /// A required pointer argument was NULL.
    NullArgument = 1,
    /// An argument is out of range or inconsistent.
    InvalidArgument = 2,
    /// An enum value passed as an integer is not one of its constants.
    InvalidEnum = 3,
    /// A caller buffer is too small; the needed size was written.
    BufferTooSmall = 4,
    /// A point has a NaN or infinite coordinate.
    NonFiniteInput = 100,
    /// Too few points, or a degenerate (collinear, all-equal) point set.
    TooFewPoints = 101,
    /// Registration found too few correspondences.
    TooFewCorrespondences = 102,
    /// A file could not be read or written.
    Io = 200,
    /// A file's contents are malformed.
    Parse = 201,
    /// A file uses a feature photofuse does not support.
    Unsupported = 202,
    /// The operation was cancelled.
    Cancelled = 900,
    /// A panic was caught at the boundary; only `_free` is valid on the handles involved.
    Panic = 901,
    /// An internal error.
    Internal = 902,
}

impl From<&Error> for pf_status {
    fn from(e: &Error) -> Self {
        match e {
            Error::InvalidParam { .. } => pf_status::InvalidArgument,
            Error::NonFinitePoint { .. } => pf_status::NonFiniteInput,
            Error::TooFewPoints { .. } | Error::DegenerateCloud { .. } => pf_status::TooFewPoints,
            Error::TooFewCorrespondences { .. } => pf_status::TooFewCorrespondences,
            Error::Io { .. } => pf_status::Io,
            Error::Parse { .. } => pf_status::Parse,
            Error::Unsupported { .. } => pf_status::Unsupported,
            Error::Cancelled => pf_status::Cancelled,
            Error::Tile { source, .. } => Self::from(source.as_ref()),
        }
    }
}

/// A static, NUL-terminated description of any status code (unknown codes included).
#[unsafe(no_mangle)]
pub extern "C" fn pf_status_str(status: u32) -> *const std::ffi::c_char {
    let s: &'static [u8] = match status {
        0 => b"ok\0",
        1 => b"null argument\0",
        2 => b"invalid argument\0",
        3 => b"invalid enum value\0",
        4 => b"buffer too small\0",
        100 => b"non-finite input\0",
        101 => b"too few points\0",
        102 => b"too few correspondences\0",
        200 => b"i/o error\0",
        201 => b"parse error\0",
        202 => b"unsupported\0",
        900 => b"cancelled\0",
        901 => b"panic\0",
        902 => b"internal error\0",
        _ => b"unknown status\0",
    };
    s.as_ptr().cast()
}
