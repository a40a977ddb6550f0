//! # lqc-study — studies with `lqc`
//!
//! What turns single runs into results: sweep specs and their jobs (stable ids, resumable
//! run files, tables and band figures, [`sweep`]), the job pool that runs independent jobs
//! side by side on this machine ([`pool`]), the figures ([`plot`]) and the experiments of
//! the paper and after it ([`experiments`]: Figures 1–3, model-free learning, discount
//! annealing). Every run goes through the library's one entry point ([`lqc::learn`]);
//! every file through [`lqc_io`]. A study is stopped by the [`lqc::CancelToken`] of its
//! [`Watch`] and shows progress through its [`Reporter`]: the `lqc` command draws
//! progress bars, Python prints nothing, and neither is linked here.
#![allow(non_snake_case)]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod experiments;
pub mod plot;
pub mod pool;
pub mod report;
pub mod sweep;
mod watch;

pub use watch::{JobsProgress, Quiet, Reporter, Watch};
