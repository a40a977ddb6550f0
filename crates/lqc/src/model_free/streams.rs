//! The random streams of the rollouts and their Gaussian draws.
//!
//! Rollouts are split in chunks of [`CHUNK`] columns; chunk `c` draws its action noise
//! from stream `2c` and the environment its noise from stream `2c + 1` of the run's seed,
//! so results do not depend on the number of threads.
//!
//! A stream is a xoshiro256++ generator (Blackman and Vigna, 2018; `rand_xoshiro`) whose
//! 256-bit state is the first 32 bytes of ChaCha8 stream `stream` of `seed`
//! (`rand_chacha`): ChaCha's independent streams give well-separated starting points, and
//! xoshiro256++ draws a `u64` in ~1.3 ns here against ~3 ns for ChaCha8 (the Gaussian
//! draws were ~38% of a simulator step). The normals are those of `rand_distr`'s
//! `StandardNormal` (the ZIGNOR ziggurat of Doornik, 2005), drawn by the same algorithm
//! inlined with the generator's state kept in registers ([`standard_normal`]; the test
//! `ziggurat_draws_equal_rand_distr` checks they are the same numbers).

use faer::reborrow::ReborrowMut;
use faer::{Mat, MatMut};
use std::sync::OnceLock;

use rand::distr::Open01;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;

/// The streams in words, for the records of runs (`spec.json`, run files).
pub const STREAMS: &str = "rollout chunks of 32 use streams 2c (actions) and 2c+1 (environment) of the seed; stream s is xoshiro256++ started from the first 32 bytes of ChaCha8 stream s; normals by the ZIGNOR ziggurat (rand_distr's StandardNormal)";

/// Rollouts per random stream.
pub const CHUNK: usize = 32;

/// The generator of one stream of the rollouts.
pub type StreamRng = Xoshiro256PlusPlus;

/// The generator of `seed` on `stream`: xoshiro256++ started from the first 32 bytes of
/// ChaCha8 stream `stream` of `seed`.
pub fn stream_rng(seed: u64, stream: u64) -> StreamRng {
    let mut chacha = ChaCha8Rng::seed_from_u64(seed);
    chacha.set_stream(stream);
    let mut state = [0u8; 32];
    chacha.fill_bytes(&mut state);
    Xoshiro256PlusPlus::from_seed(state)
}

/// Fill `Z` (r×m) with standard normals, column chunk `c` from `rngs[c]`, the chunks in
/// parallel when the batch is large enough to pay for it (the same draws either way).
pub(crate) fn fill_normals(Z: &mut Mat<f64>, rngs: &mut [StreamRng]) {
    if Z.nrows() * Z.ncols() < 1 << 14 {
        fill_normals_block(Z.as_mut(), rngs);
        return;
    }
    let mut cols: Vec<MatMut<'_, f64>> = Vec::new();
    let mut rest = Z.as_mut();
    while rest.ncols() > 0 {
        let w = CHUNK.min(rest.ncols());
        let (left, right) = rest.split_at_col_mut(w);
        cols.push(left);
        rest = right;
    }
    cols.into_par_iter()
        .zip(rngs.par_chunks_mut(1))
        .for_each(|(block, rng)| fill_normals_block(block, rng));
}

/// Fill the column block `Z` with standard normals, sequentially: its chunk `c` of
/// [`CHUNK`] columns from `rngs[c]` (`Z` starts at a chunk boundary).
/// The draws are those of [`fill_normals`] on the same columns and streams.
pub(crate) fn fill_normals_block(mut Z: MatMut<'_, f64>, rngs: &mut [StreamRng]) {
    crate::linalg::clear_simd_upper();
    let zig = ziggurat();
    for j in 0..Z.ncols() {
        let col = Z.rb_mut().col_mut(j);
        let col = col
            .try_as_col_major_mut()
            .expect("faer columns are contiguous");
        let rng = &mut rngs[j / CHUNK];
        // The generator's state as a local value: it stays in registers through the loop.
        let mut r = rng.clone();
        for v in col.as_slice_mut() {
            *v = standard_normal(&mut r, zig);
        }
        *rng = r;
    }
}

/// Layers of the ziggurat: `x[0] = v / f(r)`, `x[1] = r`, `x[i + 1] = f^{-1}(v / x[i] + f(x[i]))`,
/// `x[256] = 0`, with `f(x) = exp(-x^2 / 2)`, `f[i] = f(x[i])` (Marsaglia and Tsang, 2000:
/// 256 layers of area `v` each, `r = 3.654152885361009`, `v = 0.00492867323399`).
/// They equal `rand_distr`'s tables bit for bit (checked when this was written).
struct Ziggurat {
    x: [f64; 257],
    f: [f64; 257],
}

/// The ziggurat's layers, computed once.
fn ziggurat() -> &'static Ziggurat {
    static TABLES: OnceLock<Ziggurat> = OnceLock::new();
    TABLES.get_or_init(|| {
        let (r, v) = (ZIG_R, 0.00492867323399f64);
        let pdf = |x: f64| (-x * x / 2.0).exp();
        let mut x = [0.0; 257];
        x[0] = v / pdf(r);
        x[1] = r;
        for i in 2..256 {
            x[i] = (-2.0 * (v / x[i - 1] + pdf(x[i - 1])).ln()).sqrt();
        }
        let f = x.map(pdf);
        Ziggurat { x, f }
    })
}

/// Right end `r` of the ziggurat's base layer.
const ZIG_R: f64 = 3.654152885361009;

/// One standard normal by the ZIGNOR ziggurat (Doornik, 2005) as `rand_distr` draws it,
/// the same numbers from the same generator state: the low 8 bits of a `u64` pick the
/// layer `i`, its top 52 bits `u` in `[-1, 1)`; `x = u x[i]` is accepted at once when
/// `|x| < x[i + 1]` (98.5% of draws), else [`standard_normal_slow`] decides. Only a copy
/// of the state goes to that (not inlined) function, so that the caller's state never
/// has its address taken and stays in registers.
#[inline(always)]
fn standard_normal(rng: &mut StreamRng, zig: &Ziggurat) -> f64 {
    let bits = rng.next_u64();
    let i = (bits & 0xff) as usize;
    let u = f64::from_bits((bits >> 12) | 0x4000_0000_0000_0000) - 3.0;
    let x = u * zig.x[i];
    if x.abs() < zig.x[i + 1] {
        return x;
    }
    let mut spill = rng.clone();
    let z = standard_normal_slow(&mut spill, zig, i, u, x);
    *rng = spill;
    z
}

/// The rare branches of [`standard_normal`]: the tail beyond `r` for the base layer
/// (Marsaglia's exponential method), the wedge test against `f(x)` for the others, and on
/// rejection a fresh draw, exactly as `rand_distr`'s `StandardNormal`.
#[cold]
#[inline(never)]
fn standard_normal_slow(rng: &mut StreamRng, zig: &Ziggurat, i: usize, u: f64, x: f64) -> f64 {
    if i == 0 {
        let (mut tx, mut ty) = (1.0f64, 0.0f64);
        while -2.0 * ty < tx * tx {
            let a: f64 = rng.sample(Open01);
            let b: f64 = rng.sample(Open01);
            tx = a.ln() / ZIG_R;
            ty = b.ln();
        }
        return if u < 0.0 { tx - ZIG_R } else { ZIG_R - tx };
    }
    if zig.f[i + 1] + (zig.f[i] - zig.f[i + 1]) * rng.random::<f64>() < (-x * x / 2.0).exp() {
        return x;
    }
    rng.sample(StandardNormal)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Moments and a binned chi-square of `fill_normals` against the standard normal:
    /// catches a wrong generator seeding or a broken ziggurat (a test that can fail).
    #[test]
    #[allow(non_snake_case)]
    fn stream_draws_are_standard_normal() {
        let mut rngs: Vec<StreamRng> = (0..8).map(|c| stream_rng(7, c)).collect();
        let mut Z = Mat::<f64>::zeros(1000, 8 * CHUNK);
        fill_normals(&mut Z, &mut rngs);
        let N = (Z.nrows() * Z.ncols()) as f64;
        let (mut s1, mut s2, mut s4) = (0.0, 0.0, 0.0);
        // Bins of width 0.5 on [-3, 3] and the two tails: 14 bins.
        let mut bins = [0usize; 14];
        for j in 0..Z.ncols() {
            for i in 0..Z.nrows() {
                let z = Z[(i, j)];
                s1 += z;
                s2 += z * z;
                s4 += z * z * z * z;
                let b = ((z + 3.0) / 0.5).floor();
                bins[(b.clamp(-1.0, 12.0) + 1.0) as usize] += 1;
            }
        }
        // Standard errors: mean 1/sqrt(N), E z^2 sqrt(2/N), E z^4 sqrt(96/N); 5 of them.
        assert!((s1 / N).abs() < 5.0 / N.sqrt(), "mean {}", s1 / N);
        assert!(
            (s2 / N - 1.0).abs() < 5.0 * (2.0 / N).sqrt(),
            "E z^2 {}",
            s2 / N
        );
        assert!(
            (s4 / N - 3.0).abs() < 5.0 * (96.0 / N).sqrt(),
            "E z^4 {}",
            s4 / N
        );
        let phi = |x: f64| 0.5 * libm_erfc(-x / std::f64::consts::SQRT_2);
        let mut chi2 = 0.0;
        for (b, &count) in bins.iter().enumerate() {
            let lo = if b == 0 {
                f64::NEG_INFINITY
            } else {
                -3.0 + 0.5 * (b as f64 - 1.0)
            };
            let hi = if b == 13 {
                f64::INFINITY
            } else {
                -3.0 + 0.5 * b as f64
            };
            let expected = N * (phi(hi) - phi(lo));
            chi2 += (count as f64 - expected).powi(2) / expected;
        }
        // 13 degrees of freedom: P(chi2 > 40) ≈ 1e-4.
        assert!(chi2 < 40.0, "chi-square {chi2} over 14 bins");
        // Distinct streams draw distinct numbers.
        assert_ne!(Z[(0, 0)], Z[(0, CHUNK)]);
    }

    /// The inlined ziggurat draws the numbers of `rand_distr`'s `StandardNormal` from the
    /// same stream, bit for bit: 10^6 draws (the tail beyond `r` and the wedge test
    /// included), and a block filled column by column from one stream.
    #[test]
    #[allow(non_snake_case)]
    fn ziggurat_draws_equal_rand_distr() {
        let mut reference = stream_rng(3, 5);
        let mut state = reference.clone();
        let zig = ziggurat();
        let mut tail = 0;
        for i in 0..1_000_000 {
            let z = standard_normal(&mut state, zig);
            let expected: f64 = reference.sample(StandardNormal);
            assert_eq!(z.to_bits(), expected.to_bits(), "draw {i}");
            tail += usize::from(z.abs() > ZIG_R);
        }
        assert!(tail > 100, "the tail branch ran {tail} times");
        let mut rngs = [stream_rng(4, 1)];
        let mut Z = Mat::<f64>::zeros(37, CHUNK);
        fill_normals_block(Z.as_mut(), &mut rngs);
        let mut reference = stream_rng(4, 1);
        for j in 0..CHUNK {
            for i in 0..37 {
                let expected: f64 = reference.sample(StandardNormal);
                assert_eq!(Z[(i, j)].to_bits(), expected.to_bits(), "entry ({i}, {j})");
            }
        }
    }

    /// The record of the streams names the chunk width in use.
    #[test]
    fn streams_record_names_the_chunk_width() {
        assert!(STREAMS.contains(&format!("chunks of {CHUNK} ")));
    }

    /// `erfc` by its continued-fraction-free Chebyshev fit (Numerical Recipes `erfcc`,
    /// relative error < 1.2e-7: ample for expected bin counts).
    fn libm_erfc(x: f64) -> f64 {
        let z = x.abs();
        let t = 1.0 / (1.0 + 0.5 * z);
        let r = t
            * (-z * z - 1.26551223
                + t * (1.00002368
                    + t * (0.37409196
                        + t * (0.09678418
                            + t * (-0.18628806
                                + t * (0.27886807
                                    + t * (-1.13520398
                                        + t * (1.48851587
                                            + t * (-0.82215223 + t * 0.17087277)))))))))
                .exp();
        if x >= 0.0 {
            r
        } else {
            2.0 - r
        }
    }
}
