//! The actions of a batch of per-rollout policies, `U[:, j] (+)= sum_c (sign V[c, j])
//! M_j[:, c]`, for the reference engine's rollout loop (`u_j = L_j z_j - K_j x_j`): every
//! rollout's factor packed in one stream ([`Packed`]) and the kernel that reads it
//! ([`action_sums`]).
//!
//! Each entry of `U` is one chain of dependent additions: from zero (or from `U`), the
//! terms `(sign V[c, j]) M_j[i, c]` in the order of `c`, a product and an addition at a
//! time (no fused multiply–add). The kernels run [`ROLLOUT_GROUP`] rollouts' chains side
//! by side, blocks of rows at a time in registers; every copy does the same operations on
//! every entry in the same order, so every copy gives the same bits (tested against the
//! plain loop in `reference.rs`).

use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{MatMut, MatRef};
use multiversion::multiversion;

use crate::environment::Factors;
use crate::kernels::{column, column_mut};

/// `U[:, j] (+)= sum_c (sign V[c, j]) M_j[:, c]` for each rollout `j` with its factor
/// `M_j` of `factors` (the last past the end), from zero or (`add`) from `U`, each entry's
/// terms in the order of `c`, a product and an addition at a time. It streams every
/// rollout's own matrix at every step of a rollout loop: on a CPU with AVX2, the explicit
/// vector kernel [`action_sums_avx2`] (two 4-wide vectors a rollout for 8 rows, one for the
/// last 4 or fewer); elsewhere the portable one, compiled for AVX-512 and AVX2 and
/// dispatched at run time. The same bits from each.
pub(crate) fn action_sums(
    factors: &Packed,
    V: MatRef<'_, f64>,
    sign: f64,
    U: MatMut<'_, f64>,
    add: bool,
) {
    check_sizes(factors, V, &U);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is available (checked above); the sizes are checked.
        unsafe { action_sums_avx2(factors, V, sign, U, add) };
        return;
    }
    action_sums_portable(factors, V, sign, U, add);
}

/// The shapes [`action_sums`] relies on: `U` k×m, `V` with one row a column of the
/// factors and at least m columns, every factor k×(rows of `V`).
fn check_sizes(factors: &Packed, V: MatRef<'_, f64>, U: &MatMut<'_, f64>) {
    assert_eq!(factors.rows, U.nrows(), "a factor's rows are the actions'");
    assert_eq!(factors.cols, V.nrows(), "a factor's columns are V's rows");
    assert!(
        V.ncols() >= U.ncols() && factors.count > 0,
        "a column of V a rollout"
    );
}

/// The portable kernel of [`action_sums`]: [`ROW_BLOCK`] rows at a time ([`group_rows`]).
#[multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
fn action_sums_portable(
    factors: &Packed,
    V: MatRef<'_, f64>,
    sign: f64,
    mut U: MatMut<'_, f64>,
    add: bool,
) {
    let (k, m) = (U.nrows(), U.ncols());
    let mut j = 0;
    while j < m {
        let g = ROLLOUT_GROUP.min(m - j);
        let group: [Rollout<'_>; ROLLOUT_GROUP] = std::array::from_fn(|r| {
            let jr = j + r.min(g - 1);
            Rollout {
                M: factors.get(jr),
                v: column(V, jr),
            }
        });
        let mut first = 0;
        while first < k {
            let rows = ROW_BLOCK.min(k - first);
            let mut acc = [[0.0f64; ROW_BLOCK]; ROLLOUT_GROUP];
            if add {
                for (r, acc) in acc.iter_mut().enumerate().take(g) {
                    acc[..rows].copy_from_slice(&column(U.rb(), j + r)[first..first + rows]);
                }
            }
            group_rows(&mut acc, &group, sign, first);
            for (r, acc) in acc.iter().enumerate().take(g) {
                column_mut(U.rb_mut(), j + r)[first..first + rows].copy_from_slice(&acc[..rows]);
            }
            first += rows;
        }
        j += g;
    }
}

/// Rollouts whose sums [`action_sums`] runs side by side.
pub(crate) const ROLLOUT_GROUP: usize = 4;

/// Rows per register block of [`action_sums`]: one AVX-512 vector of `f64`.
pub(crate) const ROW_BLOCK: usize = 8;

/// One rollout's factor (packed) and the vector it multiplies.
struct Rollout<'a> {
    M: Columns<'a>,
    v: &'a [f64],
}

/// Every rollout's matrix of one factor of a [`crate::PolicyBatch::PerRollout`], packed one after
/// the other, column-major without padding (a shared factor once). The actions read each
/// rollout's gain at every step, and at n = 20, k = 10, m = 1000 the gains are 2.6 MB as
/// faer matrices (columns padded to 16 rows, each its own allocation) but 1.6 MB packed:
/// one sequential stream that fits the 2 MB L2 cache of the machine measured. The data
/// end with [`ROW_BLOCK`] zeros, so that a block of rows can always be read whole: a
/// block past a matrix's last row reads the next column's (or matrix's, or the zeros)
/// into accumulators that are dropped.
pub(crate) struct Packed {
    data: Vec<f64>,
    rows: usize,
    cols: usize,
    count: usize,
}

impl Packed {
    /// Pack `factors`.
    pub(crate) fn of(factors: Factors<'_>) -> Self {
        let (rows, count) = (factors.nrows(), factors.len());
        let cols = factors.each().next().map_or(0, |M| M.ncols());
        let mut data = Vec::with_capacity(rows * cols * count + ROW_BLOCK);
        for M in factors.each() {
            for c in 0..cols {
                data.extend(M.col(c).iter().copied());
            }
        }
        data.extend([0.0; ROW_BLOCK]);
        Self {
            data,
            rows,
            cols,
            count,
        }
    }

    /// Rollout `j`'s matrix (the last one past the end, the only one if shared).
    #[inline(always)]
    fn get(&self, j: usize) -> Columns<'_> {
        let size = self.rows * self.cols;
        let start = j.min(self.count - 1) * size;
        Columns {
            data: &self.data[start..start + size + ROW_BLOCK],
            stride: self.rows,
        }
    }
}

/// A packed column-major matrix: column `c` starts at `c * stride`. One bounds check a
/// column instead of a view built for each (the kernel reads a column per product).
#[derive(Clone, Copy)]
struct Columns<'a> {
    data: &'a [f64],
    stride: usize,
}

impl<'a> Columns<'a> {
    /// [`ROW_BLOCK`] entries from row `first` of column `c` (past the column's end: the
    /// next column's, or the padding).
    #[inline(always)]
    fn col(&self, c: usize, first: usize) -> &'a [f64; ROW_BLOCK] {
        let start = c * self.stride + first;
        self.data[start..start + ROW_BLOCK]
            .try_into()
            .expect("ROW_BLOCK entries")
    }
}

/// Adds rows `first..first + ROW_BLOCK` of `sum_c (sign v_c) M[:, c]` to `acc` for each
/// rollout of `group`, as [`action_sums`] says (rows past the matrices' last are sums of
/// other entries, for the caller to drop).
#[inline(always)]
fn group_rows(
    acc: &mut [[f64; ROW_BLOCK]; ROLLOUT_GROUP],
    group: &[Rollout<'_>; ROLLOUT_GROUP],
    sign: f64,
    first: usize,
) {
    for c in 0..group[0].v.len() {
        for (acc, g) in acc.iter_mut().zip(group) {
            add_column(acc, g.M.col(c, first), sign * g.v[c]);
        }
    }
}

/// `acc[i] += a * col[i]` (a product, then an addition).
#[inline(always)]
fn add_column(acc: &mut [f64; ROW_BLOCK], col: &[f64; ROW_BLOCK], a: f64) {
    for i in 0..ROW_BLOCK {
        acc[i] += a * col[i];
    }
}

/// The AVX2 kernel of [`action_sums`]: for a group of [`ROLLOUT_GROUP`] rollouts, 8 rows
/// at a time in two 4-wide vectors a rollout (8 accumulators), then the last 4 rows or
/// fewer in one; per column `c`, each rollout's `sign V[c, j]` broadcast, multiplied by
/// its factor's column and added (`_mm256_mul_pd`, then `_mm256_add_pd`: the scalar
/// kernel's operations, lane by lane). A block reads whole vectors of a factor's column
/// past its last row (the next column's entries, or [`Packed`]'s padding) into lanes
/// that are dropped; `U` is read and written through a buffer of the block's rows.
///
/// # Safety
/// The CPU must have AVX2, and the sizes must be those [`check_sizes`] checks.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
// Column `c` indexes the four rollouts' vectors and factors at once.
#[allow(clippy::needless_range_loop)]
unsafe fn action_sums_avx2(
    factors: &Packed,
    V: MatRef<'_, f64>,
    sign: f64,
    mut U: MatMut<'_, f64>,
    add: bool,
) {
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd, _mm256_setzero_pd,
        _mm256_storeu_pd,
    };
    let (k, m, n) = (U.nrows(), U.ncols(), V.nrows());
    let mut j = 0;
    while j < m {
        let g = ROLLOUT_GROUP.min(m - j);
        let M: [Columns<'_>; ROLLOUT_GROUP] =
            std::array::from_fn(|r| factors.get(j + r.min(g - 1)));
        let v: [&[f64]; ROLLOUT_GROUP] = std::array::from_fn(|r| &column(V, j + r.min(g - 1))[..n]);
        let stride = M[0].stride;
        // Every block read below ends within its factor's slice: it starts at
        // `c * stride + first` with `c < n` and `first < stride`, and reads ROW_BLOCK.
        assert!(M
            .iter()
            .all(|f| f.stride == stride && f.data.len() == n * stride + ROW_BLOCK));
        let mut first = 0;
        while first < k {
            let rows = (k - first).min(ROW_BLOCK);
            // Two vectors a rollout for more than 4 rows, else one.
            let wide = rows > 4;
            let mut buf = [[0.0f64; ROW_BLOCK]; ROLLOUT_GROUP];
            if add {
                for (r, b) in buf.iter_mut().enumerate().take(g) {
                    b[..rows].copy_from_slice(&column(U.rb(), j + r)[first..first + rows]);
                }
            }
            // SAFETY: AVX2 is available (the caller's contract); `buf`'s rows hold
            // ROW_BLOCK entries, and every factor's block is within its slice (asserted).
            unsafe {
                let mut lo: [__m256d; ROLLOUT_GROUP] = [_mm256_setzero_pd(); ROLLOUT_GROUP];
                let mut hi: [__m256d; ROLLOUT_GROUP] = [_mm256_setzero_pd(); ROLLOUT_GROUP];
                if add {
                    for r in 0..ROLLOUT_GROUP {
                        lo[r] = _mm256_loadu_pd(buf[r].as_ptr());
                        hi[r] = _mm256_loadu_pd(buf[r].as_ptr().add(4));
                    }
                }
                let base: [*const f64; ROLLOUT_GROUP] =
                    std::array::from_fn(|r| M[r].data.as_ptr().add(first));
                if wide {
                    for c in 0..n {
                        for r in 0..ROLLOUT_GROUP {
                            let a = _mm256_set1_pd(sign * v[r][c]);
                            let p = base[r].add(c * stride);
                            lo[r] = _mm256_add_pd(lo[r], _mm256_mul_pd(a, _mm256_loadu_pd(p)));
                            hi[r] =
                                _mm256_add_pd(hi[r], _mm256_mul_pd(a, _mm256_loadu_pd(p.add(4))));
                        }
                    }
                } else {
                    for c in 0..n {
                        for r in 0..ROLLOUT_GROUP {
                            let a = _mm256_set1_pd(sign * v[r][c]);
                            let p = base[r].add(c * stride);
                            lo[r] = _mm256_add_pd(lo[r], _mm256_mul_pd(a, _mm256_loadu_pd(p)));
                        }
                    }
                }
                for r in 0..ROLLOUT_GROUP {
                    _mm256_storeu_pd(buf[r].as_mut_ptr(), lo[r]);
                    _mm256_storeu_pd(buf[r].as_mut_ptr().add(4), hi[r]);
                }
            }
            for (r, b) in buf.iter().enumerate().take(g) {
                column_mut(U.rb_mut(), j + r)[first..first + rows].copy_from_slice(&b[..rows]);
            }
            first += rows;
        }
        j += g;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    /// Entries of many magnitudes and both signs (and some zeros), so that the sums round.
    fn entries(r: usize, c: usize, seed: usize) -> Mat<f64> {
        Mat::from_fn(r, c, |i, j| {
            let h = (i * 7919 + j * 104_729 + seed * 1_299_709) % 1_000_003;
            if h.is_multiple_of(17) {
                return 0.0;
            }
            let x = (h as f64 / 1_000_003.0 - 0.5) * 10f64.powi((h % 9) as i32 - 4);
            if h.is_multiple_of(5) {
                -x
            } else {
                x
            }
        })
    }

    /// The AVX2 kernel gives the portable kernel's bits for every shape of row block
    /// (rows below, at, between and past the 4- and 8-row blocks), of rollout group (below
    /// and past one) and of factor (shared, one each, fewer than the rollouts), from zero
    /// and added to `U`, with either sign.
    #[test]
    fn the_avx2_kernel_gives_the_portable_kernels_bits() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: nothing to compare");
            return;
        }
        let mut seed = 0;
        for k in [1, 2, 3, 4, 5, 7, 8, 9, 10, 12, 13, 16, 17, 20] {
            for n in [1, 2, 5, 10, 20] {
                for (m, policies) in [(1, 1), (3, 3), (4, 4), (5, 5), (9, 9), (7, 2)] {
                    seed += 1;
                    let Ms: Vec<Mat<f64>> = (0..policies)
                        .map(|p| entries(k, n, seed * 31 + p))
                        .collect();
                    let V = entries(n, m, seed * 37 + 1);
                    let U0 = entries(k, m, seed * 41 + 2);
                    for shared in [false, true] {
                        let factors = if shared {
                            Factors::Same(Ms[0].as_ref())
                        } else {
                            Factors::Each(&Ms)
                        };
                        let packed = Packed::of(factors);
                        for (sign, add) in [(1.0, false), (-1.0, true), (-1.0, false)] {
                            let (mut fast, mut plain) = (U0.clone(), U0.clone());
                            check_sizes(&packed, V.as_ref(), &fast.as_mut());
                            // SAFETY: AVX2 checked above, sizes checked.
                            unsafe {
                                action_sums_avx2(&packed, V.as_ref(), sign, fast.as_mut(), add)
                            };
                            action_sums_portable(&packed, V.as_ref(), sign, plain.as_mut(), add);
                            for j in 0..m {
                                for i in 0..k {
                                    assert_eq!(
                                        fast[(i, j)].to_bits(),
                                        plain[(i, j)].to_bits(),
                                        "k {k} n {n} m {m} shared {shared} add {add} ({i}, {j})"
                                    );
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}
