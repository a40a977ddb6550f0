//! The Hautus (PBH) test: is `(sqrt(gamma) A, sqrt(gamma) B)` stabilizable?
//!
//! The pair is stabilizable exactly when every eigenvalue `lambda` of `sqrt(gamma) A` with
//! `|lambda| >= 1` is reachable from `B`: its left eigenvector `w` (`w^T A = lambda w^T`)
//! has `w^T B != 0` (Hautus 1969). Numerically, a mode counts as unreachable when
//! `|w^T B|_2 <= UNREACHABLE_TOLERANCE |w|_2 |B|_F`. The Riccati solver asks this only
//! after it failed, so that it says "not stabilizable" only with such a mode in hand
//! (the scaling by `sqrt(gamma)` moves the moduli, not the eigenvectors).

use faer::{c64, MatRef};

/// A mode whose left eigenvector `w` has `|w^T B|_2 <= UNREACHABLE_TOLERANCE |w|_2 |B|_F`
/// is taken as unreachable: moving it would need a gain of order `1 / UNREACHABLE_TOLERANCE`
/// times the others, beyond what double precision resolves.
pub const UNREACHABLE_TOLERANCE: f64 = 1e-10;

/// What the Hautus test found among the modes of `sqrt(gamma) A` with `|lambda| >= 1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UnstableModes {
    /// There are none: `rho(sqrt(gamma) A) < 1`, and `K = 0` stabilizes.
    None {
        /// `rho(sqrt(gamma) A)`.
        spectral_radius: f64,
    },
    /// One is not reachable from `B`: no gain moves it, the pair is not stabilizable.
    Unreachable {
        /// The mode, an eigenvalue of `sqrt(gamma) A`.
        eigenvalue: c64,
        /// `|w^T B|_2 / (|w|_2 |B|_F)` for its left eigenvector `w`.
        reach: f64,
    },
    /// Every one is reachable, so a stabilizing gain exists.
    Reachable {
        /// `rho(sqrt(gamma) A)`.
        spectral_radius: f64,
        /// The smallest `|w^T B|_2 / (|w|_2 |B|_F)` among them.
        least_reach: f64,
    },
    /// The eigendecomposition of `A^T` failed or was not finite: no verdict.
    Unknown,
}

/// The Hautus test of `(sqrt(gamma) A, B)`: `rho(sqrt(gamma) A)` from the balanced
/// eigenvalues ([`crate::linalg::spectral_radius`]), then, when it is at least 1, the
/// eigendecomposition of `A^T` (its eigenvectors are `A`'s left eigenvectors). `O(n^3)`;
/// for diagnosis, not for loops.
#[allow(non_snake_case)]
pub fn unstable_modes(A: MatRef<'_, f64>, B: MatRef<'_, f64>, gamma: f64) -> UnstableModes {
    let s = gamma.sqrt();
    // The radius from the balanced eigenvalue computation, robust to bad scaling.
    let spectral_radius = s * crate::linalg::spectral_radius(A);
    if spectral_radius < 1.0 {
        return UnstableModes::None { spectral_radius };
    }
    let Ok(eig) = A.transpose().to_owned().eigen() else {
        return UnstableModes::Unknown;
    };
    let (U, S) = (eig.U(), eig.S().column_vector());
    let b_norm = B.norm_l2();
    let (n, k) = (A.nrows(), B.ncols());
    let mut least: Option<(f64, c64)> = None;
    for i in 0..n {
        let lambda = S[i] * s;
        if !(lambda.re.is_finite() && lambda.im.is_finite()) {
            return UnstableModes::Unknown;
        }
        if lambda.norm() < 1.0 {
            continue;
        }
        let w = U.col(i);
        let w_norm = (0..n).map(|l| w[l].norm_sqr()).sum::<f64>().sqrt();
        // |w^T B|_2 (no conjugation: w^T A = lambda w^T).
        let wB = (0..k)
            .map(|j| {
                (0..n)
                    .map(|l| w[l] * B[(l, j)])
                    .fold(c64::new(0.0, 0.0), |a, b| a + b)
                    .norm_sqr()
            })
            .sum::<f64>()
            .sqrt();
        let reach = if w_norm > 0.0 && b_norm > 0.0 {
            wB / (w_norm * b_norm)
        } else {
            0.0
        };
        if !reach.is_finite() {
            return UnstableModes::Unknown;
        }
        if least.is_none_or(|(r, _)| reach < r) {
            least = Some((reach, lambda));
        }
    }
    match least {
        // The balanced radius is at least 1, but no computed eigenvalue is.
        None => UnstableModes::Unknown,
        Some((reach, eigenvalue)) if reach <= UNREACHABLE_TOLERANCE => {
            UnstableModes::Unreachable { eigenvalue, reach }
        }
        Some((least_reach, _)) => UnstableModes::Reachable {
            spectral_radius,
            least_reach,
        },
    }
}

#[cfg(test)]
#[allow(non_snake_case)]
mod tests {
    use super::*;
    use faer::Mat;

    #[test]
    fn an_unreachable_unstable_mode_is_found() {
        // x1 grows by 2 a step and B does not reach it.
        let A = faer::mat![[2.0, 0.0], [0.0, 0.5]];
        let B = faer::mat![[0.0], [1.0]];
        match unstable_modes(A.as_ref(), B.as_ref(), 0.9) {
            UnstableModes::Unreachable { eigenvalue, reach } => {
                assert!((eigenvalue.re - 2.0 * 0.9f64.sqrt()).abs() < 1e-14);
                assert!(eigenvalue.im == 0.0 && reach == 0.0);
            }
            other => panic!("{other:?}"),
        }
        // The discount makes the same pair stabilizable: sqrt(0.2) * 2 < 1.
        assert!(matches!(
            unstable_modes(A.as_ref(), B.as_ref(), 0.2),
            UnstableModes::None { spectral_radius } if (spectral_radius - 2.0 * 0.2f64.sqrt()).abs() < 1e-14
        ));
    }

    #[test]
    fn a_coupled_unstable_mode_is_reachable() {
        // The unstable mode is reached through the coupling A_12 = 1 only.
        let A = faer::mat![[2.0, 1.0], [0.0, 0.5]];
        let B = faer::mat![[0.0], [1.0]];
        match unstable_modes(A.as_ref(), B.as_ref(), 0.9) {
            UnstableModes::Reachable {
                spectral_radius,
                least_reach,
            } => {
                assert!((spectral_radius - 2.0 * 0.9f64.sqrt()).abs() < 1e-14);
                // w = (1.5, 1) / |w| for lambda = 2: w^T B = 1 / sqrt(3.25).
                assert!(
                    (least_reach - 1.0 / 3.25f64.sqrt()).abs() < 1e-12,
                    "{least_reach}"
                );
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn complex_unstable_modes_are_tested_with_complex_eigenvectors() {
        // A rotation by 90 degrees scaled by 2 (modes 2i, -2i) in the first two states,
        // driven only through the third state, which it does not feed: unreachable.
        let mut A = Mat::<f64>::zeros(3, 3);
        A[(0, 1)] = -2.0;
        A[(1, 0)] = 2.0;
        A[(2, 2)] = 0.1;
        let B = faer::mat![[0.0], [0.0], [1.0]];
        assert!(matches!(
            unstable_modes(A.as_ref(), B.as_ref(), 0.9),
            UnstableModes::Unreachable { eigenvalue, .. } if (eigenvalue.norm() - 2.0 * 0.9f64.sqrt()).abs() < 1e-13
        ));
        // Driven through the first state: both modes reachable, each with |w^T B| = |w_1|.
        let B = faer::mat![[1.0], [0.0], [0.0]];
        match unstable_modes(A.as_ref(), B.as_ref(), 0.9) {
            UnstableModes::Reachable { least_reach, .. } => {
                assert!((least_reach - 0.5f64.sqrt()).abs() < 1e-12, "{least_reach}")
            }
            other => panic!("{other:?}"),
        }
    }
}
