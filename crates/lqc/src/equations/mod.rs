//! Matrix equations: Stein (discrete Lyapunov) and discounted Riccati, each with
//! a fast and a robust method and a residual check.

pub mod riccati;
pub mod schur;
pub mod sda;
pub mod single;
pub mod stabilizability;
pub mod stein;
pub mod stein_residual;

pub use riccati::{
    solve_riccati, solve_riccati_with, Precision, RiccatiSolution, SdaPrecision,
    SINGLE_PRECISION_SDA_MIN_N,
};
pub use sda::LOW_RANK_SDA_MIN_N;
pub use stein::{
    solve_stein, solve_stein_transposed, solve_stein_with, SteinMethod, SteinParams, SteinSolution,
    SteinSolver,
};
pub use stein_residual::Verification;
