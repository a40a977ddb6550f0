//! The spectral radius from the Krylov–Schur iteration against every eigenvalue, on
//! matrices whose spectrum is known: `A = Q T Q^T` with `Q` orthogonal and `T` (quasi)
//! upper triangular, so the eigenvalues are `T`'s diagonal (blocks).

use faer::{Mat, MatRef, Par};
use lqc::krylov_radius::{krylov_radius, krylov_radius_with};
use lqc::spectral_radius;
use lqc::tuning::{spectral_radius_with, KRYLOV_RADIUS_MIN_N};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

const N: usize = KRYLOV_RADIUS_MIN_N + 20;

fn gaussian(n: usize, seed: u64) -> Mat<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Mat::from_fn(n, n, |_, _| StandardNormal.sample(&mut rng))
}

/// `Q T Q^T` with a random orthogonal `Q` and `T` = `diag` on the diagonal (2×2 blocks
/// where `blocks` says), plus a strictly upper part of size `upper / sqrt(n)` (non-normal).
fn with_spectrum(
    t_top: &[(usize, [[f64; 2]; 2])],
    rest: impl Fn(usize) -> f64,
    upper: f64,
) -> Mat<f64> {
    let n = N;
    let g = gaussian(n, 3);
    let q = g.qr().compute_Q();
    let mut t = Mat::<f64>::zeros(n, n);
    let mut taken = vec![false; n];
    for &(i, b) in t_top {
        for r in 0..2 {
            for c in 0..2 {
                t[(i + r, i + c)] = b[r][c];
            }
        }
        taken[i] = true;
        taken[i + 1] = true;
    }
    for i in 0..n {
        if !taken[i] {
            t[(i, i)] = rest(i);
        }
    }
    let u = gaussian(n, 4);
    for j in 0..n {
        for i in 0..j {
            if t[(i + 1, i)] == 0.0 || i + 1 != j {
                t[(i, j)] += upper * u[(i, j)] / (n as f64).sqrt();
            }
        }
    }
    &q * &t * q.transpose()
}

/// Every eigenvalue, as the fallback computes them (the balanced matrix, sequentially).
fn full(a: MatRef<'_, f64>) -> f64 {
    let b = lqc::matrix::balanced(a);
    spectral_radius_with(b.as_ref().map_or(a, |b| b.as_ref()), Par::Seq)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The eigenvalues in `[-0.8, 0.8]` below the top ones.
fn spread(i: usize) -> f64 {
    0.8 * (((i * 37) % 101) as f64 / 50.0 - 1.0)
}

/// The 2×2 block of the eigenvalues `r e^(+-i theta)`.
fn rotation(r: f64, theta: f64) -> [[f64; 2]; 2] {
    [
        [r * theta.cos(), -r * theta.sin()],
        [r * theta.sin(), r * theta.cos()],
    ]
}

/// Four top eigenvalues within 3e-4 of `top` (one of them negative), then [`spread`].
fn cluster(top: f64) -> impl Fn(usize) -> f64 {
    move |i| match i {
        0 => top,
        1 => top * (1.0 - 1e-4),
        2 => -top * (1.0 - 2e-4),
        3 => top * (1.0 - 3e-4),
        _ => spread(i),
    }
}

#[test]
fn a_random_matrix_with_a_disc_of_eigenvalues_agrees_with_every_eigenvalue() {
    let a = gaussian(N, 1) * (0.9 / (N as f64).sqrt());
    let k = krylov_radius(a.as_ref()).expect("a certificate");
    assert!(k.relative_residual <= 1e-12, "{k:?}");
    assert!(rel(spectral_radius(a.as_ref()), full(a.as_ref())) <= 1e-10);
}

#[test]
fn clustered_top_eigenvalues_agree_with_every_eigenvalue() {
    let top = 0.9;
    let a = with_spectrum(&[], cluster(top), 0.3);
    let r = spectral_radius(a.as_ref());
    assert!(krylov_radius(a.as_ref()).is_some());
    assert!(rel(r, top) <= 1e-10, "{r}");
    assert!(rel(r, full(a.as_ref())) <= 1e-10);
}

#[test]
fn a_complex_top_pair_agrees_with_every_eigenvalue() {
    let r0 = 0.95;
    let (block, second) = (rotation(r0, 0.7), rotation(0.9, 1.3));
    let a = with_spectrum(&[(0, block), (5, second)], spread, 0.3);
    let r = spectral_radius(a.as_ref());
    assert!(krylov_radius(a.as_ref()).is_some());
    assert!(rel(r, r0) <= 1e-10, "{r}");
    assert!(rel(r, full(a.as_ref())) <= 1e-10);
}

#[test]
fn a_defective_top_eigenvalue_goes_to_every_eigenvalue() {
    // A Jordan block of 0.95: a backward error of eps moves its eigenvalues by sqrt(eps).
    let a = with_spectrum(&[(0, [[0.95, 1.0], [0.0, 0.95]])], spread, 0.3);
    assert_eq!(
        krylov_radius(a.as_ref()),
        None,
        "a near-multiple top eigenvalue has no certificate"
    );
    let r = spectral_radius(a.as_ref());
    assert_eq!(
        r,
        full(a.as_ref()),
        "the fallback is the full decomposition, bit for bit"
    );
    assert!(rel(r, 0.95) <= 1e-6, "{r}");
}

#[test]
fn a_radius_within_1e_8_of_one_agrees_with_every_eigenvalue() {
    let top = 1.0 - 5e-9;
    let a = with_spectrum(&[], |i| if i == 7 { top } else { 0.99 * spread(i) }, 0.3);
    let r = spectral_radius(a.as_ref());
    assert!(krylov_radius(a.as_ref()).is_some());
    assert!(rel(r, top) <= 1e-10, "{r}");
    assert!(r < 1.0, "the radius stays on the stable side: {r}");
    assert!(rel(r, full(a.as_ref())) <= 1e-10);
}

#[test]
fn without_convergence_within_its_restarts_the_full_decomposition_answers() {
    let a = gaussian(N, 2) * (0.9 / (N as f64).sqrt());
    assert_eq!(krylov_radius_with(a.as_ref(), 0), None);
    assert!(rel(spectral_radius(a.as_ref()), full(a.as_ref())) <= 1e-10);
}

#[test]
fn small_and_unusable_matrices_take_no_krylov_path() {
    let small = gaussian(KRYLOV_RADIUS_MIN_N - 1, 5);
    assert_eq!(spectral_radius(small.as_ref()), full(small.as_ref()));
    let zero = Mat::<f64>::zeros(N, N);
    assert_eq!(krylov_radius(zero.as_ref()), None);
    assert_eq!(spectral_radius(zero.as_ref()), 0.0);
    let mut bad = gaussian(N, 6);
    bad[(3, 4)] = f64::NAN;
    assert_eq!(krylov_radius(bad.as_ref()), None);
    assert_eq!(spectral_radius(bad.as_ref()), f64::INFINITY);
}

/// `a^(2^j)` by squaring, as a doubling computes it.
fn power(a: &Mat<f64>, j: u32) -> Mat<f64> {
    (0..j).fold(a.clone(), |p, _| &p * &p)
}

/// On `a^16` the iteration finds the same radius, certified on `a`, for each spectrum above
/// (a disc, a cluster, a complex pair, a radius within 1e-8 of one).
#[test]
fn on_a_power_the_radius_agrees_with_every_eigenvalue() {
    let pair = rotation(0.95, 0.7);
    let near_one = 1.0 - 5e-9;
    let cases = [
        gaussian(N, 1) * (0.9 / (N as f64).sqrt()),
        with_spectrum(&[], cluster(0.9), 0.3),
        with_spectrum(&[(0, pair)], spread, 0.3),
        with_spectrum(
            &[],
            |i| if i == 7 { near_one } else { 0.99 * spread(i) },
            0.3,
        ),
    ];
    for (case, a) in cases.iter().enumerate() {
        let k = lqc::krylov_radius::krylov_radius_of_power(a.as_ref(), power(a, 4).as_ref(), 16)
            .unwrap_or_else(|| panic!("case {case}: a certificate"));
        assert_eq!(k.power, 16);
        assert!(k.relative_residual <= 1e-12, "case {case}: {k:?}");
        assert!(
            rel(k.radius, full(a.as_ref())) <= 1e-10,
            "case {case}: {k:?}"
        );
    }
    assert!(rel(krylov_radius_of_power_radius(&cases[3]), near_one) <= 1e-10);
}

fn krylov_radius_of_power_radius(a: &Mat<f64>) -> f64 {
    lqc::matrix::spectral_radius_from_power(a.as_ref(), power(a, 4).as_ref(), 16)
}

/// Where the power merges what `a` keeps apart (`0.9` and `-0.9`: one eigenvalue `0.9^16`
/// twice), or the top is defective, the power gives no certificate, and
/// `spectral_radius_from_power` answers from `a` itself (Krylov on `a`, then every
/// eigenvalue).
#[test]
fn a_power_that_merges_the_top_eigenvalues_falls_back_to_the_matrix() {
    let mirrored = with_spectrum(
        &[],
        |i| match i {
            0 => 0.9,
            1 => -0.9,
            _ => spread(i),
        },
        0.3,
    );
    let defective = with_spectrum(&[(0, [[0.95, 1.0], [0.0, 0.95]])], spread, 0.3);
    for (name, a) in [("mirrored", &mirrored), ("defective", &defective)] {
        let on_power =
            lqc::krylov_radius::krylov_radius_of_power(a.as_ref(), power(a, 4).as_ref(), 16);
        assert_eq!(on_power, None, "{name}");
        assert_eq!(
            krylov_radius_of_power_radius(a).to_bits(),
            spectral_radius(a.as_ref()).to_bits(),
            "{name}"
        );
    }
    assert!(rel(krylov_radius_of_power_radius(&mirrored), 0.9) <= 1e-10);
}

/// A power that is not the matrix's (here of another matrix) fails the certificate on
/// the matrix: only the residual on `a` is trusted.
#[test]
fn a_power_of_another_matrix_gives_no_certificate() {
    let a = gaussian(N, 1) * (0.9 / (N as f64).sqrt());
    let b = gaussian(N, 7) * (0.9 / (N as f64).sqrt());
    assert_eq!(
        lqc::krylov_radius::krylov_radius_of_power(a.as_ref(), power(&b, 4).as_ref(), 16),
        None
    );
    assert_eq!(
        lqc::krylov_radius::krylov_radius_of_power(a.as_ref(), power(&a, 4).as_ref(), 0),
        None,
        "m = 0 is refused"
    );
}
