//! The crate's error type: every error names where (file, key, actor,
//! service) and what was expected, so a user can act on it.

use std::path::{Path, PathBuf};

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file (manifest, modality, world, config, domain) is unreadable or invalid.
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
    /// A value given on the command line, a socket or in parameters is invalid.
    #[error("{0}")]
    Invalid(String),
    /// An iceoryx2 operation failed.
    #[error("bus: {0}")]
    Bus(String),
    /// An sm function failed while running.
    #[error("actor '{actor}': {message}")]
    Actor { actor: String, message: String },
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

impl Error {
    pub fn file(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::File { path: path.as_ref().to_path_buf(), message: message.into() }
    }

    pub fn invalid(message: impl Into<String>) -> Self {
        Error::Invalid(message.into())
    }

    pub fn actor(actor: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Actor { actor: actor.into(), message: message.into() }
    }
}

/// Reads a file, naming it in the error.
pub fn read_file(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::file(path, format!("cannot read: {e}")))
}

/// Parses TOML text into `T`, naming the file, the line and column and the key in the error.
pub fn parse_toml<T: serde::de::DeserializeOwned>(path: &Path, text: &str) -> Result<T> {
    toml::from_str(text).map_err(|e| {
        let mut message = e.message().to_string();
        if let Some(span) = e.span() {
            let (line, col) = line_col(text, span.start);
            message = format!("line {line}, column {col}: {message}");
        }
        Error::file(path, message)
    })
}

/// 1-based line and column of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, col)
}

/// What kind of JSON value `v` is, for error messages ("expected a string, found an array").
pub fn json_kind(v: &serde_json::Value) -> &'static str {
    use serde_json::Value;
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}
