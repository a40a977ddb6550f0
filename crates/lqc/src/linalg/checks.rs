//! Validation of user matrices: finite entries, shapes, symmetry, semi-definiteness and
//! definiteness with a scale-aware tolerance; each error names the matrix and the entry.

use faer::{Mat, MatRef};

use super::symmetrize;
use crate::matrix::{cholesky_lower, eigenvalues_sym};

use crate::error::ProblemError;

/// Check every entry is finite; the error names the matrix and the first bad index.
pub(crate) fn check_finite(name: &'static str, a: MatRef<'_, f64>) -> Result<(), ProblemError> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            let v = a[(i, j)];
            if !v.is_finite() {
                return Err(ProblemError::NonFinite {
                    matrix: name,
                    row: i,
                    col: j,
                    value: v,
                });
            }
        }
    }
    Ok(())
}

/// Check the shape; the error names the matrix and both shapes.
pub(crate) fn check_shape(
    name: &'static str,
    a: MatRef<'_, f64>,
    rows: usize,
    cols: usize,
) -> Result<(), ProblemError> {
    if a.nrows() != rows || a.ncols() != cols {
        return Err(ProblemError::Shape {
            matrix: name,
            rows: a.nrows(),
            cols: a.ncols(),
            expected_rows: rows,
            expected_cols: cols,
        });
    }
    Ok(())
}

/// Check symmetry up to `1e-10 * max(1, max|a_ij|)`; the error carries the largest asymmetry.
pub(crate) fn check_symmetric(name: &'static str, a: MatRef<'_, f64>) -> Result<(), ProblemError> {
    let n = a.nrows();
    let scale = a.norm_max().max(1.0);
    let (mut worst, mut wi, mut wj) = (0.0_f64, 0, 0);
    for j in 0..n {
        for i in (j + 1)..n {
            let d = (a[(i, j)] - a[(j, i)]).abs();
            if d > worst {
                worst = d;
                wi = i;
                wj = j;
            }
        }
    }
    if worst > 1e-10 * scale {
        return Err(ProblemError::NotSymmetric {
            matrix: name,
            row: wi,
            col: wj,
            asymmetry: worst,
        });
    }
    Ok(())
}

/// Smallest eigenvalue of the symmetric part of `a`.
pub(crate) fn min_eigenvalue(name: &'static str, a: MatRef<'_, f64>) -> Result<f64, ProblemError> {
    let mut s = a.to_owned();
    symmetrize(&mut s);
    let ev = eigenvalues_sym(s.as_ref()).ok_or(ProblemError::Eigen(name))?;
    Ok(ev.first().copied().unwrap_or(0.0))
}

/// Rounding tolerance for definiteness tests: `100 n eps max|a_ij|`.
fn definiteness_tol(a: MatRef<'_, f64>) -> f64 {
    1e2 * f64::EPSILON * (a.nrows() as f64) * a.norm_max()
}

/// The diagonal of `a` if every off-diagonal entry is exactly zero (`W = w I`, `D0 = I`
/// and other diagonal inputs are common; their definiteness is read off the diagonal).
pub(crate) fn diagonal(a: MatRef<'_, f64>) -> Option<Vec<f64>> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            if i != j && a[(i, j)] != 0.0 {
                return None;
            }
        }
    }
    Some((0..a.nrows()).map(|i| a[(i, i)]).collect())
}

/// Check positive semidefiniteness up to rounding (`lambda_min >= -100 n eps max|a_ij|`).
///
/// Fast paths: a diagonal matrix is read off its diagonal; otherwise a Cholesky
/// factorization of `A + tol I` succeeds (`n^3/3` flops). Only when it fails is the
/// smallest eigenvalue computed, to decide and to report it. The factorizations here run
/// with the current call's parallelism ([`cholesky_lower`]), not faer's global one, which
/// started rayon's global pool even inside `lqc_sim::kernels::sequential` (a sweep's job,
/// Python's `threads=1`).
pub(crate) fn check_psd(name: &'static str, a: MatRef<'_, f64>) -> Result<(), ProblemError> {
    let tol = definiteness_tol(a).max(f64::MIN_POSITIVE);
    if let Some(d) = diagonal(a) {
        let min = d.iter().copied().fold(f64::INFINITY, f64::min);
        if min < -tol {
            return Err(ProblemError::NotPositiveSemidefinite {
                matrix: name,
                min_eigenvalue: min,
            });
        }
        return Ok(());
    }
    let shifted = Mat::from_fn(a.nrows(), a.ncols(), |i, j| {
        a[(i, j)] + if i == j { tol } else { 0.0 }
    });
    if cholesky_lower(shifted.as_ref()).is_some() {
        return Ok(());
    }
    let min = min_eigenvalue(name, a)?;
    if min < -tol {
        return Err(ProblemError::NotPositiveSemidefinite {
            matrix: name,
            min_eigenvalue: min,
        });
    }
    Ok(())
}

/// Check positive definiteness: a Cholesky factorization must succeed with pivots that
/// are not negligible (`l_ii^2 > 100 n eps max|a_ij|`). On failure the smallest eigenvalue
/// is computed for the message.
pub(crate) fn check_pd(name: &'static str, a: MatRef<'_, f64>) -> Result<(), ProblemError> {
    let tol = definiteness_tol(a);
    if let Some(d) = diagonal(a) {
        // A diagonal matrix's eigenvalues are its entries, exactly: positive is definite,
        // however ill-conditioned (R = diag(1e15, 1) is solved, as SciPy solves it).
        let min = d.iter().copied().fold(f64::INFINITY, f64::min);
        if d.iter().all(|&v| v > 0.0) {
            return Ok(());
        }
        return Err(ProblemError::NotPositiveDefinite {
            matrix: name,
            min_eigenvalue: min,
            tolerance: tol,
        });
    }
    if let Some(l) = cholesky_lower(a) {
        if (0..a.nrows()).all(|i| l[(i, i)] * l[(i, i)] > tol) {
            return Ok(());
        }
    }
    let min = min_eigenvalue(name, a)?;
    if min > 0.0 {
        // Positive, but within rounding of singular: say so, with the condition number.
        let max = norm_2_sym(a);
        return Err(ProblemError::IllConditioned {
            matrix: name,
            condition: max / min,
            min_eigenvalue: min,
            tolerance: tol,
        });
    }
    Err(ProblemError::NotPositiveDefinite {
        matrix: name,
        min_eigenvalue: min,
        tolerance: tol,
    })
}

/// The largest eigenvalue in absolute value of a symmetric matrix (its 2-norm).
fn norm_2_sym(a: MatRef<'_, f64>) -> f64 {
    let mut s = a.to_owned();
    symmetrize(&mut s);
    eigenvalues_sym(s.as_ref())
        .map(|e| e.iter().fold(0.0f64, |m, v| m.max(v.abs())))
        .unwrap_or(f64::NAN)
}
