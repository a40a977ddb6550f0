//! The CLI's error: one line for the user and an exit code.

use std::fmt;

/// Exit code for bad input (file, shape, value, unstable policy, ...).
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit code for a failure that is not the input's fault (writing output, ...).
pub const EXIT_FAILURE: i32 = 1;

/// An error the CLI prints as one line on stderr.
#[derive(Debug)]
pub struct CliError {
    /// The message, naming the file, the matrix or field, and what is wrong.
    pub message: String,
    /// The process exit code.
    pub code: i32,
}

impl CliError {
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

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for CliError {}

/// Result alias of the CLI.
pub type CliResult<T> = Result<T, CliError>;
