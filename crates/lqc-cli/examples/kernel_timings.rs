//! In-process timings of the kernels on problems written by `lqc generate --npy`, for
//! `bench/compare.py` (which times SciPy on the same files in the same run).
//!
//! Usage: kernel_timings <problem_stem_dir> <stem> <gamma> <repeats>
//! Prints one JSON object of median and all times (seconds) and residuals.
#![allow(non_snake_case)]

use std::path::Path;

use faer::Mat;
use lqc::equations::riccati::solve_riccati;

#[path = "common/timing.rs"]
mod timing;
use lqc::equations::stein::solve_stein;
use timing::{median, read, time};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = Path::new(&args[1]);
    let stem = &args[2];
    let gamma: f64 = args[3].parse().unwrap();
    let reps: usize = args[4].parse().unwrap();
    let A = read(&dir.join(format!("{stem}_A.npy")));
    let B = read(&dir.join(format!("{stem}_B.npy")));
    let Q = read(&dir.join(format!("{stem}_Q.npy")));
    let R = read(&dir.join(format!("{stem}_R.npy")));
    let (n, k) = (A.nrows(), B.ncols());
    // Stein problem 1: P_K of the paper's initial policy K0 = 0.01.
    let K0 = Mat::from_fn(k, n, |_, _| 0.01);
    let L = &A - &B * &K0;
    let M = &Q + K0.transpose() * &R * &K0;
    let (t_stein, s1) = time(reps, || solve_stein(L.as_ref(), M.as_ref(), gamma).unwrap());
    // Stein problem 2: the same L rescaled to rho(sqrt(gamma) L) = 0.99 (written for SciPy too).
    let rho = lqc::linalg::spectral_radius(L.as_ref()) * gamma.sqrt();
    let L99 = &L * faer::Scale(0.99 / rho);
    let (t_stein99, s2) = time(reps, || {
        solve_stein(L99.as_ref(), M.as_ref(), gamma).unwrap()
    });
    let (t_ric, r) = time(reps, || {
        solve_riccati(A.as_ref(), B.as_ref(), Q.as_ref(), R.as_ref(), gamma).unwrap()
    });
    // One IPO iteration from K0 = 0.01, Sigma0 = I: evaluate P_K (Stein), then the update.
    let problem = lqc::Lqc::new(A.clone(), B.clone(), Q.clone(), R.clone(), gamma, 1.0).unwrap();
    let pol = lqc::GaussianPolicy::paper_initial(&problem);
    let (t_ipo, _) = time(reps, || {
        use lqc::Update;
        let ev = lqc::evaluate_value(&problem, &pol).unwrap();
        lqc::Ipo.step(&problem, &pol, &ev).unwrap()
    });
    println!(
        "{{\"n\": {n}, \"k\": {k}, \"stein_rho\": {rho}, \"stein\": {}, \"stein_times\": {:?}, \"stein_residual\": {:e}, \"stein_steps\": {}, \
\"stein99\": {}, \"stein99_times\": {:?}, \"stein99_residual\": {:e}, \"stein99_steps\": {}, \
\"riccati\": {}, \"riccati_times\": {:?}, \"riccati_residual\": {:e}, \"ipo\": {}, \"ipo_times\": {:?}}}",
        median(t_stein.clone()), t_stein, s1.residual, s1.doubling_steps,
        median(t_stein99.clone()), t_stein99, s2.residual, s2.doubling_steps,
        median(t_ric.clone()), t_ric, r.residual, median(t_ipo.clone()), t_ipo
    );
}
