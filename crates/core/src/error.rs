//! The library's one error type.
//!
//! Every fallible function returns [`Result`]. Errors that concern a file name it
//! (`path`), so the binary can print one line that says which file and why.

use std::path::PathBuf;

/// Everything that can go wrong in trunkline.
///
/// New variants may be added; match with a wildcard arm.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The operating system refused a read or write.
    #[error("{}: {source}", path.display())]
    Io {
        /// File concerned.
        path: PathBuf,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A file was read but its content is malformed or unsupported.
    #[error("{}: {message}", path.display())]
    Format {
        /// File concerned.
        path: PathBuf,
        /// What is wrong, in words.
        message: String,
    },
    /// A parameter is out of range or inconsistent.
    #[error("invalid parameter `{name}`: {message}")]
    Param {
        /// Parameter name as it appears in the TOML file (`stage.field`).
        name: String,
        /// What is wrong.
        message: String,
    },
    /// Input data handed to the library (not a file) is unusable.
    #[error("invalid input: {0}")]
    Input(String),
    /// A value handed to the library (a coordinate, a pose, a landmark) is NaN or
    /// infinite.
    #[error("invalid input: {what} is not finite")]
    NonFinite {
        /// What is not finite, in words.
        what: String,
    },
    /// Input that must hold something (an image, a mask, a set of points) holds nothing.
    #[error("invalid input: {what}")]
    Empty {
        /// What is empty and what follows, in words.
        what: String,
    },
    /// Two images (or an image and its mask) that must have one size do not.
    #[error("invalid input: {what}: {}×{} and {}×{}", expected.0, expected.1, got.0, got.1)]
    SizeMismatch {
        /// Which images.
        what: String,
        /// Width and height of the first, pixels.
        expected: (u32, u32),
        /// Width and height of the second, pixels.
        got: (u32, u32),
    },
    /// A point lies farther from the sensor origin than sensor-frame coordinates (f32)
    /// can hold at millimetre precision: the origin given is not where the sensor was
    /// (typically a geo-referenced file read with the default origin).
    #[error(
        "{}point {index} lies {distance_m:.0} m from the sensor origin {origin_m:?}: scans are \
         processed in the sensor frame, so the sensor origin must be given in file coordinates",
        path.as_ref().map(|p| format!("{}: ", p.display())).unwrap_or_default()
    )]
    FarFromOrigin {
        /// File concerned, when the points came from one.
        path: Option<PathBuf>,
        /// Index of the point in its file or cloud.
        index: u64,
        /// Its largest coordinate relative to the origin, metres.
        distance_m: f64,
        /// The origin used, in file coordinates, metres.
        origin_m: [f64; 3],
    },
    /// The command line asks for something that cannot be done (an output that is also
    /// an input, two outputs on one file).
    #[error("{0}")]
    Usage(String),
    /// Rows were pushed out of order into a streaming extractor.
    #[error("row {got} pushed after row {last}: rows must come in one monotonic order")]
    RowOrder {
        /// Index of the previous row.
        last: u32,
        /// Index of the offending row.
        got: u32,
    },
}

impl Error {
    /// Shorthand for a [`Error::Format`] error.
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Format {
            path: path.into(),
            message: message.into(),
        }
    }

    /// Shorthand for a [`Error::Io`] error.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// Shorthand for a [`Error::Param`] error.
    pub fn param(name: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Param {
            name: name.into(),
            message: message.into(),
        }
    }
}

/// `Result` with the library's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
