//! The `lqc` command line as a library: the file formats (problem, policy and run files,
//! CSV), atomic output, progress, plots, the subcommands, and sweeps — shared by the
//! binary `lqc` (`main.rs`: flag parsing and the process-wide setup) and the Python
//! package (`lqc.sweep` runs the same jobs and writes the same folder).
//!
//! Thin layer: parse input into the library's settings, call it, render the result.

pub mod atomic;
pub mod commands;
pub mod error;
pub mod input;
pub mod json_stream;
pub mod memory;
pub mod npy;
pub mod output;
pub mod plot;
pub mod pool;
pub mod progress;
pub mod runfile;
pub mod sweep;
