//! Real Schur decomposition `A = Z T Z^T` (Z orthogonal, T upper quasi-triangular).
//!
//! faer 0.24 keeps its real Schur routine private. Its public pieces give one:
//! the Hessenberg reduction `A = U H U^T`, then the real QZ algorithm on the pencil
//! `(H, I)`, which returns `H = Q S Z^T`, `I = Q T_B Z^T`. With `B = I` the triangular
//! orthogonal `T_B = Q^T Z` is `diag(±1)` up to rounding, so `Z` (accumulated onto `U`)
//! is a Schur basis of `A`, and `T = Z^T A Z` is quasi-triangular with the block
//! pattern of `S`. We form `T` explicitly and report what falls outside the pattern
//! (`dropped`) so that callers can verify the decomposition.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::evd::hessenberg;
use faer::linalg::gevd::qz_real;
use faer::linalg::gevd::GeneralizedSchurParams;
use faer::linalg::householder;
use faer::{Conj, Mat, MatRef};

use crate::linalg::{mul, par};

/// A real Schur form `A = Z T Z^T`.
#[allow(non_snake_case)]
pub struct RealSchur {
    /// Orthogonal Schur vectors.
    pub Z: Mat<f64>,
    /// Upper quasi-triangular factor (1×1 and 2×2 diagonal blocks).
    pub T: Mat<f64>,
    /// Diagonal blocks as `(start, size)` with size 1 or 2, in order.
    pub blocks: Vec<(usize, usize)>,
    /// `||Z^T A Z - T||_F / ||A||_F`: the part of `Z^T A Z` outside the quasi-triangular pattern.
    pub dropped: f64,
}

/// Compute the real Schur form of a square matrix. `None` if QZ does not converge
/// (only for non-finite input).
#[allow(non_snake_case)]
pub fn real_schur(A: MatRef<'_, f64>) -> Option<RealSchur> {
    let n = A.nrows();
    assert_eq!(n, A.ncols());
    if !A.is_all_finite() {
        return None;
    }
    if n == 1 {
        return Some(RealSchur {
            Z: Mat::identity(1, 1),
            T: A.to_owned(),
            blocks: vec![(0, 1)],
            dropped: 0.0,
        });
    }
    let parallel = par();
    let bs = faer::linalg::qr::no_pivoting::factor::recommended_block_size::<f64>(n - 1, n - 1);
    let mut qz_params: GeneralizedSchurParams = faer::auto!(f64);
    // faer 0.24.4's blocked QZ (aggressive early deflation) stalls on the pencil
    // (H, I) for some sizes: measured 3.6 s at n = 80, 7.7 s at n = 100 and 173 s at
    // n = 1000 on random closed loops, against 0.008 s, 0.013 s and 10 s unblocked
    // (same backward error). The unblocked sweep is predictable; use it always.
    qz_params.blocking_threshold = usize::MAX;
    let req = StackReq::any_of(&[
        hessenberg::hessenberg_in_place_scratch::<f64>(n, bs, parallel, Default::default()),
        householder::apply_block_householder_sequence_on_the_right_in_place_scratch::<f64>(
            n - 1,
            bs,
            n - 1,
        ),
        qz_real::hessenberg_to_qz_scratch::<f64>(n, parallel, qz_params),
    ]);
    let mut buf = MemBuffer::new(req);
    let stack = MemStack::new(&mut buf);

    let mut H = A.to_owned();
    let mut hh = Mat::<f64>::zeros(bs, n - 1);
    hessenberg::hessenberg_in_place(H.as_mut(), hh.as_mut(), parallel, stack, Default::default());
    let mut U = Mat::<f64>::identity(n, n);
    householder::apply_block_householder_sequence_on_the_right_in_place_with_conj(
        H.as_ref().submatrix(1, 0, n - 1, n - 1),
        hh.as_ref(),
        Conj::No,
        U.as_mut().submatrix_mut(1, 1, n - 1, n - 1),
        parallel,
        stack,
    );
    for j in 0..n {
        for i in (j + 2)..n {
            H[(i, j)] = 0.0;
        }
    }
    let mut Bm = Mat::<f64>::identity(n, n);
    let mut Qm = U.clone();
    let mut Zm = U;
    let mut alphar = faer::Col::<f64>::zeros(n);
    let mut alphai = faer::Col::<f64>::zeros(n);
    let mut beta = faer::Col::<f64>::zeros(n);
    qz_real::hessenberg_to_qz(
        H.as_mut(),
        Bm.as_mut(),
        Some(Qm.as_mut()),
        Some(Zm.as_mut()),
        alphar.as_mut(),
        alphai.as_mut(),
        beta.as_mut(),
        faer::linalg::evd::ComputeEigenvectors::Yes,
        parallel,
        qz_params,
        stack,
    );
    if !H.is_all_finite() || !Zm.is_all_finite() {
        return None;
    }
    // Block pattern from S (= H after QZ): a nonzero subdiagonal starts a 2×2 block.
    let mut blocks = Vec::with_capacity(n);
    let mut i = 0;
    while i < n {
        if i + 1 < n && H[(i + 1, i)] != 0.0 {
            blocks.push((i, 2));
            i += 2;
        } else {
            blocks.push((i, 1));
            i += 1;
        }
    }
    let mut T = mul(Zm.transpose(), mul(A, Zm.as_ref()).as_ref());
    let mut dropped_sq = 0.0;
    for &(start, size) in &blocks {
        let last = start + size - 1;
        for j in start..=last {
            for i in (last + 1)..n {
                dropped_sq += T[(i, j)] * T[(i, j)];
                T[(i, j)] = 0.0;
            }
        }
    }
    let scale = A.norm_l2().max(f64::MIN_POSITIVE);
    Some(RealSchur {
        Z: Zm,
        T,
        blocks,
        dropped: dropped_sq.sqrt() / scale,
    })
}
