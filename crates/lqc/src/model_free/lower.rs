//! Products of a lower-triangular matrix with a batch of rollouts, and the quadratic
//! costs built on them.
//!
//! The simulator and the rollouts multiply small lower-triangular matrices (the
//! Cholesky factor `L` of `Sigma`, the cost forms of `Q` and `R`) with wide batches
//! (k×w or n×w, `w` ~ 128 rollouts a thread), sequentially. faer's triangular product
//! recurses down to small blocks there and measured as slow as the full product
//! (n = 100, w = 128: 38.5 µs against 38.0 µs; k = 50: 13.9 µs against 9.8 µs).
//! [`LowerFactor`] instead cuts the rows into a few blocks of at least [`ROW_BLOCK`] rows
//! and multiplies each block row by the columns left of the diagonal with one full
//! product (75% of the full flops at n = 100, at full-product speed); a diagonal factor
//! (`Sigma = sigma I`, `Q = I`) is a row scaling.

use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, Mat, MatMut, MatRef, Par};

use crate::linalg::{column, column_mut, dot, gemm_with};

/// Fewest rows of a block: the height of faer's widest product kernel on AVX-512 (48);
/// thinner blocks run its masked edge kernels.
const ROW_BLOCK: usize = 48;

/// A lower-triangular matrix `T` (only its lower triangle is read) prepared for the
/// products `T X` with wide batches `X`.
#[allow(non_snake_case)]
pub(crate) struct LowerFactor {
    /// `T` with zeros above the diagonal.
    T: Mat<f64>,
    /// Row `b` of the blocks is `starts[b]..starts[b + 1]`.
    starts: Vec<usize>,
    /// `T`'s diagonal, when `T` is diagonal.
    diagonal: Option<Vec<f64>>,
}

impl LowerFactor {
    /// The factor of the lower triangle of `T` (square).
    #[allow(non_snake_case)]
    pub(crate) fn new(T: MatRef<'_, f64>) -> Self {
        let n = T.nrows();
        let T = Mat::from_fn(n, n, |i, j| if i >= j { T[(i, j)] } else { 0.0 });
        let diagonal = (0..n)
            .all(|j| (j + 1..n).all(|i| T[(i, j)] == 0.0))
            .then(|| (0..n).map(|i| T[(i, i)]).collect());
        // Blocks of exactly ROW_BLOCK rows (faer's full kernels), the last one taking the
        // rest (n = 100: 48 + 52 rows).
        let blocks = (n / ROW_BLOCK).max(1);
        let mut starts: Vec<usize> = (0..blocks).map(|b| b * ROW_BLOCK).collect();
        starts.push(n);
        Self {
            T,
            starts,
            diagonal,
        }
    }

    /// `dst = T X` (`X` n×w, `dst` n×w), with `par` for the products.
    #[allow(non_snake_case)]
    pub(crate) fn mul_into(&self, mut dst: MatMut<'_, f64>, X: MatRef<'_, f64>, par: Par) {
        if let Some(d) = &self.diagonal {
            for j in 0..X.ncols() {
                let x = column(X, j);
                let y = column_mut(dst.rb_mut(), j);
                for ((y, x), d) in y.iter_mut().zip(x).zip(d) {
                    *y = d * x;
                }
            }
            return;
        }
        for b in self.starts.windows(2) {
            let (r0, r1) = (b[0], b[1]);
            gemm_with(
                dst.rb_mut().subrows_mut(r0, r1 - r0),
                Accum::Replace,
                self.T.as_ref().submatrix(r0, 0, r1 - r0, r1),
                X.subrows(0, r1),
                1.0,
                par,
            );
        }
    }
}

/// The quadratic form `x^T S x` of a symmetric `S`, evaluated column by column for a
/// batch `X`: `x^T S x = x^T T x` with the lower-triangular `T = tril(S) + tril(S, -1)`
/// (the strictly lower part doubled), and `T X` is a [`LowerFactor`] product.
pub(crate) struct QuadraticForm {
    lower: LowerFactor,
}

impl QuadraticForm {
    /// The form of the symmetric `S` (only its lower triangle is read).
    #[allow(non_snake_case)]
    pub(crate) fn new(S: MatRef<'_, f64>) -> Self {
        let n = S.nrows();
        let T = Mat::from_fn(n, n, |i, j| match i.cmp(&j) {
            std::cmp::Ordering::Greater => 2.0 * S[(i, j)],
            std::cmp::Ordering::Equal => S[(i, i)],
            std::cmp::Ordering::Less => 0.0,
        });
        Self {
            lower: LowerFactor::new(T.as_ref()),
        }
    }

    /// `out[j] += x_j^T S x_j` for the columns `x_j` of `X`, using `scratch` (same shape as `X`).
    #[allow(non_snake_case)]
    pub(crate) fn add_to(
        &self,
        X: MatRef<'_, f64>,
        mut scratch: MatMut<'_, f64>,
        out: &mut [f64],
        par: Par,
    ) {
        self.lower.mul_into(scratch.rb_mut(), X, par);
        for (j, o) in out.iter_mut().enumerate() {
            *o += dot(column(X, j), column(scratch.rb(), j));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matrix(r: usize, c: usize, seed: usize) -> Mat<f64> {
        Mat::from_fn(r, c, |i, j| {
            (((i * 31 + j * 17 + seed * 7) % 23) as f64) / 23.0 - 0.5
        })
    }

    /// Blocked and diagonal products against the full product of the lower triangle, for
    /// sizes with one, two and several blocks and ragged last blocks.
    #[test]
    #[allow(non_snake_case)]
    fn lower_products_equal_the_full_product() {
        for (n, w) in [(1, 3), (7, 5), (50, 33), (100, 128), (131, 40), (250, 17)] {
            let S = matrix(n, n, n);
            let X = matrix(n, w, w);
            let T = Mat::from_fn(n, n, |i, j| if i >= j { S[(i, j)] } else { 0.0 });
            let expected = &T * &X;
            let mut got = Mat::<f64>::zeros(n, w);
            LowerFactor::new(S.as_ref()).mul_into(got.as_mut(), X.as_ref(), Par::Seq);
            let err = (&got - &expected).norm_max();
            assert!(
                err <= 1e-12 * expected.norm_max().max(1.0),
                "n {n} w {w}: {err}"
            );
            let D = Mat::from_fn(n, n, |i, j| if i == j { S[(i, i)] } else { 0.0 });
            let factor = LowerFactor::new(D.as_ref());
            assert!(factor.diagonal.is_some());
            factor.mul_into(got.as_mut(), X.as_ref(), Par::Seq);
            assert_eq!(got, &D * &X, "diagonal n {n}");
        }
    }

    /// `x^T S x` of every column against `diag(X^T S X)`.
    #[test]
    #[allow(non_snake_case)]
    fn quadratic_form_matches_the_direct_product() {
        let (n, w) = (100, 70);
        let G = matrix(n, n, 3);
        let S = G.transpose() * &G;
        let X = matrix(n, w, 5);
        let direct = X.transpose() * &S * &X;
        let mut out = vec![1.0; w];
        let mut scratch = Mat::<f64>::zeros(n, w);
        QuadraticForm::new(S.as_ref()).add_to(X.as_ref(), scratch.as_mut(), &mut out, Par::Seq);
        for j in 0..w {
            let want = 1.0 + direct[(j, j)];
            assert!((out[j] - want).abs() <= 1e-12 * want.abs(), "column {j}");
        }
    }
}
