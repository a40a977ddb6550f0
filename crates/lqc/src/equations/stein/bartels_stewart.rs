//! The robust path: Bartels–Stewart on the real Schur form `F = Z T Z^T`, solving
//! `Y = Z^T M Z + T^T Y T` block column by block column, then `X = Z Y Z^T`; certified
//! `rho(F) < 1` and an exact residual check.

use faer::{Mat, MatRef};

use super::{SteinMethod, SteinSolution, STEIN_TOLERANCE};
use crate::equations::schur::real_schur;
use crate::equations::stein_residual::{stein_residual, Verification};
use crate::error::SteinError;
use crate::linalg::{mul, spectral_radius, symmetrize};

/// The robust path: certify `rho(F) < 1` (else [`SteinError::NotStable`] with it), solve by
/// Bartels–Stewart and check the exact residual (else [`SteinError::Inaccurate`]).
/// `doubling_steps` records the doubling tried before, if any.
#[allow(non_snake_case)]
pub(super) fn bartels_stewart_checked(
    F: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    doubling_steps: usize,
) -> Result<SteinSolution, SteinError> {
    let rho = spectral_radius(F);
    if rho >= 1.0 || !rho.is_finite() {
        return Err(SteinError::NotStable {
            spectral_radius: rho,
        });
    }
    let X = bartels_stewart(F, M)?;
    let residual = stein_residual(F, M, X.as_ref());
    if residual <= STEIN_TOLERANCE {
        return Ok(SteinSolution {
            X,
            residual,
            verification: Verification::Exact,
            method: SteinMethod::BartelsStewart,
            doubling_steps,
        });
    }
    Err(SteinError::Inaccurate {
        residual,
        tolerance: STEIN_TOLERANCE,
        spectral_radius: rho,
    })
}

/// Bartels–Stewart for `X = M + F^T X F` on the real Schur form of `F`.
#[allow(non_snake_case, clippy::needless_range_loop)]
fn bartels_stewart(F: MatRef<'_, f64>, M: MatRef<'_, f64>) -> Result<Mat<f64>, SteinError> {
    let n = F.nrows();
    let schur = real_schur(F).ok_or(SteinError::Schur)?;
    if schur.dropped > 1e-10 {
        return Err(SteinError::Schur);
    }
    let Z = schur.Z.as_ref();
    let T = schur.T.as_ref();
    let TT = T.transpose().to_owned();
    let Mt = mul(Z.transpose(), mul(M, Z).as_ref());
    let blocks = &schur.blocks;
    let mut Y = Mat::<f64>::zeros(n, n);
    for (jb, &(cj, bj)) in blocks.iter().enumerate() {
        // W = Y[0:cj, 0:cj] T[0:cj, J]: the terms sum_{l<J} Y[k,l] T[l,J] for rows k < J.
        let W = if cj > 0 {
            mul(
                Y.as_ref().submatrix(0, 0, cj, cj),
                T.submatrix(0, cj, cj, bj),
            )
        } else {
            Mat::zeros(0, bj)
        };
        // G[i] = sum_{k<i} T[k,i]^T V_k, accumulated by rank updates.
        let mut G = Mat::<f64>::zeros(cj + bj, bj);
        for &(ci, bi) in &blocks[..=jb] {
            let mut WI = [[0.0f64; 2]; 2];
            if ci == cj {
                for p in 0..bi {
                    for q in 0..bj {
                        let mut s = 0.0;
                        for l in 0..cj {
                            s += Y[(l, cj + p)] * T[(l, cj + q)];
                        }
                        WI[p][q] = s;
                    }
                }
            } else {
                for p in 0..bi {
                    for q in 0..bj {
                        WI[p][q] = W[(ci + p, q)];
                    }
                }
            }
            let mut rhs = [[0.0f64; 2]; 2];
            for p in 0..bi {
                for q in 0..bj {
                    let mut s = Mt[(ci + p, cj + q)] + G[(ci + p, q)];
                    for r in 0..bi {
                        s += T[(ci + r, ci + p)] * WI[r][q];
                    }
                    rhs[p][q] = s;
                }
            }
            let YIJ = solve_small_stein(T, ci, bi, cj, bj, &rhs)?;
            let mut V = [[0.0f64; 2]; 2];
            for p in 0..bi {
                for q in 0..bj {
                    let mut s = WI[p][q];
                    for r in 0..bj {
                        s += YIJ[p][r] * T[(cj + r, cj + q)];
                    }
                    V[p][q] = s;
                    Y[(ci + p, cj + q)] = YIJ[p][q];
                    Y[(cj + q, ci + p)] = YIJ[p][q];
                }
            }
            let lo = ci + bi;
            let hi = cj + bj;
            for q in 0..bj {
                for p in 0..bi {
                    let v = V[p][q];
                    if v == 0.0 {
                        continue;
                    }
                    let col = TT.as_ref().col(ci + p);
                    for r in lo..hi {
                        G[(r, q)] += col[r] * v;
                    }
                }
            }
        }
    }
    let mut X = mul(Z, mul(Y.as_ref(), Z.transpose()).as_ref());
    symmetrize(&mut X);
    Ok(X)
}

/// Solve the `bi×bj` system `Y - T_II^T Y T_JJ = rhs` (at most 4 unknowns) by
/// Gaussian elimination with partial pivoting.
#[allow(non_snake_case, clippy::needless_range_loop)]
fn solve_small_stein(
    T: MatRef<'_, f64>,
    ci: usize,
    bi: usize,
    cj: usize,
    bj: usize,
    rhs: &[[f64; 2]; 2],
) -> Result<[[f64; 2]; 2], SteinError> {
    let m = bi * bj;
    let mut a = [[0.0f64; 5]; 4];
    for q in 0..bj {
        for p in 0..bi {
            let row = p + bi * q;
            for s in 0..bj {
                for r in 0..bi {
                    let col = r + bi * s;
                    let delta = if row == col { 1.0 } else { 0.0 };
                    a[row][col] = delta - T[(ci + r, ci + p)] * T[(cj + s, cj + q)];
                }
            }
            a[row][4] = rhs[p][q];
        }
    }
    let scale = a
        .iter()
        .take(m)
        .flat_map(|r| r[..m].iter())
        .fold(0.0f64, |s, v| s.max(v.abs()));
    for c in 0..m {
        let piv = (c..m)
            .max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))
            .unwrap_or(c);
        if a[piv][c].abs() <= 1e-14 * scale {
            return Err(SteinError::Singular);
        }
        a.swap(c, piv);
        for r in (c + 1)..m {
            let f = a[r][c] / a[c][c];
            for cc in c..m {
                a[r][cc] -= f * a[c][cc];
            }
            a[r][4] -= f * a[c][4];
        }
    }
    let mut x = [0.0f64; 4];
    for r in (0..m).rev() {
        let mut s = a[r][4];
        for cc in (r + 1)..m {
            s -= a[r][cc] * x[cc];
        }
        x[r] = s / a[r][r];
    }
    let mut out = [[0.0f64; 2]; 2];
    for q in 0..bj {
        for p in 0..bi {
            out[p][q] = x[p + bi * q];
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::equations::stein::doubling::doubling_from;
    use crate::equations::stein::stein_residual;

    #[test]
    fn bartels_stewart_matches_doubling_small() {
        let L = faer::mat![[0.5, 0.3, 0.0], [-0.4, 0.5, 0.1], [0.0, 0.2, 0.3]];
        let M = faer::mat![[1.0, 0.1, 0.0], [0.1, 2.0, 0.3], [0.0, 0.3, 1.5]];
        let F = L.clone() * faer::Scale(0.9f64.sqrt());
        let (Xd, _) = doubling_from(F.as_ref(), M.to_owned(), 40, 1e-17).unwrap();
        let Xb = bartels_stewart(F.as_ref(), M.as_ref()).unwrap();
        let diff = (&Xd - &Xb).norm_l2() / Xd.norm_l2();
        assert!(diff < 1e-13, "diff {diff}");
        assert!(stein_residual(F.as_ref(), M.as_ref(), Xb.as_ref()) < 1e-14);
    }
}
