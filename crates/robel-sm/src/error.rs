//! The error type of robel and of every sm function: each error names where
//! (file, key, actor, service) and what was expected, so a user can act on it.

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
