//! Why a scenario cannot be run.

use thiserror::Error;

/// A scenario that cannot be run: an unreadable file, malformed JSON, an
/// unknown or mistyped field, or a value out of range. Every variant names
/// the field or the text it comes from; quoted input is escaped and clipped
/// (`scenario::text`), so a message is one bounded line.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The scenario file cannot be read.
    #[error("cannot read scenario file {file}: {message}")]
    Read {
        /// The file, as given.
        file: String,
        /// Why it cannot be read.
        message: String,
    },
    /// The text is not JSON.
    #[error("malformed JSON at line {line}, column {column}: {message}")]
    Json {
        /// What is wrong, and the field being read.
        message: String,
        /// 1-based line.
        line: usize,
        /// 1-based column, in characters.
        column: usize,
    },
    /// A field is unknown, missing, repeated or of the wrong type.
    #[error("{field}: {message}")]
    Field {
        /// Dotted path of the field (`the top level` for the whole scenario).
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// A value is out of range.
    #[error("{field} {rule} (got {got})")]
    Invalid {
        /// Dotted path of the field.
        field: String,
        /// The rule it breaks, e.g. `must be > 0`.
        rule: String,
        /// The value it has.
        got: String,
    },
    /// A `--set PATH=VALUE` override cannot be applied.
    #[error("--set {path}: {message}")]
    Override {
        /// The dotted path given.
        path: String,
        /// Why it cannot be applied.
        message: String,
    },
    /// An error in the text that `origin` names: a file, `the embedded
    /// default scenario`, or `--set PATH`.
    #[error("{origin}: {error}")]
    In {
        /// Where the text came from.
        origin: String,
        /// What is wrong in it.
        error: Box<ScenarioError>,
    },
}

impl ScenarioError {
    /// Wraps a `serde_json` syntax error with its position.
    pub fn json(e: serde_json::Error) -> Self {
        Self::Json {
            message: super::text::clean(&e.to_string()),
            line: e.line(),
            column: e.column(),
        }
    }

    /// This error, said to come from `origin`.
    pub fn within(self, origin: impl Into<String>) -> Self {
        Self::In {
            origin: origin.into(),
            error: Box::new(self),
        }
    }
}
