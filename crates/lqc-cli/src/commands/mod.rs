//! One module per subcommand: parse raw flags (in `main.rs`), call the library, write results.

pub mod bounds;
pub mod evaluate;
pub mod experiment;
pub mod generate;
pub mod model_free;
pub mod solve;
pub mod train;
pub mod transfer;

use crate::error::CliError;

/// Map a library error about the problem file to a CLI error naming the file.
pub fn problem_error(path: &std::path::Path, e: impl std::fmt::Display) -> CliError {
    CliError::input(format!("{}: {e}", path.display()))
}
