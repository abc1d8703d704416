//! The crate's error type. Every variant names the file, argument or index at fault.

use std::path::PathBuf;

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in photofuse.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A parameter is out of range or inconsistent.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParam { name: String, reason: String },

    /// A point has a NaN or infinite coordinate.
    #[error("{what}: point {index} has a non-finite coordinate ({x}, {y}, {z})")]
    NonFinitePoint { what: String, index: usize, x: f64, y: f64, z: f64 },

    /// A cloud has too few points for the operation.
    #[error("{what}: {found} points, at least {required} required")]
    TooFewPoints { what: String, found: usize, required: usize },

    /// A cloud is degenerate: all points equal, or all on one line.
    #[error("{what}: degenerate point set ({reason})")]
    DegenerateCloud { what: String, reason: String },

    /// Registration found too few correspondences to estimate a transform.
    #[error("too few correspondences: {found} found, at least {required} required ({context})")]
    TooFewCorrespondences { found: usize, required: usize, context: String },

    /// An operating-system I/O error on a file.
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },

    /// A file's contents are malformed: truncated, counts that do not match, bad tokens.
    #[error("{}: {message}", path.display())]
    Parse { path: PathBuf, message: String },

    /// A file uses a feature photofuse does not support (a property type, a format version).
    #[error("{}: unsupported: {message}", path.display())]
    Unsupported { path: PathBuf, message: String },

    /// The caller cancelled a long operation.
    #[error("cancelled")]
    Cancelled,

    /// One tile of a tiled colouring failed: which tile, its input file, and why.
    #[error("tile {tile} ({}): {source}", file.display())]
    Tile { tile: usize, file: PathBuf, source: Box<Error> },
}

impl Error {
    /// Shorthand for [`Error::InvalidParam`].
    pub fn invalid_param(name: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidParam { name: name.into(), reason: reason.into() }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }

    /// Shorthand for [`Error::Parse`].
    pub fn parse(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Parse { path: path.into(), message: message.into() }
    }
}
