//! The error a user reads: one line (naming the file, the matrix or field, and what is
//! wrong) and the exit code of its class.

use std::fmt;

/// Exit code for bad input (file, shape, value, unstable policy, ...).
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit code for a failure that is not the input's fault (writing output, ...).
pub const EXIT_FAILURE: i32 = 1;

/// An error a front end shows as one line (the CLI on stderr, Python as an exception).
#[derive(Debug)]
pub struct UserError {
    /// The message, naming the file, the matrix or field, and what is wrong.
    pub message: String,
    /// The process exit code.
    pub code: i32,
}

impl UserError {
    /// Bad input (exit code 2).
    pub fn input(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
            code: EXIT_BAD_INPUT,
        }
    }
    /// Other failure (exit code 1).
    pub fn failure(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
            code: EXIT_FAILURE,
        }
    }
}

impl fmt::Display for UserError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for UserError {}

/// A result whose error is a [`UserError`].
pub type UserResult<T> = Result<T, UserError>;
