//! The library's error type.
//!
//! Every error names what it is about: a file and line for bad input, a joint for a bad skeleton,
//! a path for I/O. Messages are lowercase and carry the offending value and what would be accepted.

use std::path::PathBuf;

/// Errors returned by the omg library.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// Input text is malformed at a known line (1-based).
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong and what was expected.
        message: String,
    },
    /// Input text is malformed at a known line and column (both 1-based).
    #[error("{}:{line}:{column}: {message}", path.display())]
    At {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// 1-based column (in characters).
        column: usize,
        /// What is wrong and what was expected.
        message: String,
    },
    /// Input is malformed as a whole (no single line to blame).
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A skeleton breaks one of its invariants.
    #[error("skeleton '{skeleton}': {message}")]
    Skeleton {
        /// The skeleton's name.
        skeleton: String,
        /// What is wrong.
        message: String,
    },
    /// A clip does not fit its skeleton or has bad values.
    #[error("clip: {0}")]
    Clip(String),
    /// An argument is out of range or unsupported.
    #[error("{0}")]
    Argument(String),
    /// A tensor operation failed. Inputs are checked before they reach the network, so this is
    /// an internal error (a bug in omg); candle's error is kept as the source.
    #[error(
        "internal error in the network (a bug in omg; please report it with the command): {0}"
    )]
    Tensor(#[source] candle_core::Error),
}

/// The library's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Converts a candle error into omg's [`Error::Tensor`], keeping it as the source.
pub(crate) fn ce(e: candle_core::Error) -> Error {
    Error::Tensor(e)
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// A parse error at `line` of `path`.
    pub fn parse(path: impl Into<PathBuf>, line: usize, message: impl Into<String>) -> Self {
        Error::Parse {
            path: path.into(),
            line,
            message: message.into(),
        }
    }

    /// An error at byte `offset` of `text`, the contents of `path`.
    pub fn at(
        path: impl Into<PathBuf>,
        text: &str,
        offset: usize,
        message: impl Into<String>,
    ) -> Self {
        let offset = offset.min(text.len());
        let mut end = offset;
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        let before = &text[..end];
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        Error::At {
            path: path.into(),
            line: before.matches('\n').count() + 1,
            column: before[line_start..].chars().count() + 1,
            message: message.into(),
        }
    }

    /// An error about `path` as a whole.
    pub fn invalid(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Invalid {
            path: path.into(),
            message: message.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tensor_error_says_it_is_internal_and_keeps_candles_error() {
        let shape =
            candle_core::Tensor::zeros((2, 3), candle_core::DType::F32, &candle_core::Device::Cpu)
                .and_then(|t| t.reshape(7))
                .unwrap_err();
        let e = ce(shape);
        let text = e.to_string();
        assert!(text.starts_with("internal error in the network"), "{text}");
        assert!(text.contains("Shape mismatch"), "{text}");
        let source = std::error::Error::source(&e).expect("a source");
        assert!(source.downcast_ref::<candle_core::Error>().is_some());
    }
}
