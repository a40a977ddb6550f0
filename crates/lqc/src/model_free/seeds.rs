//! Every random draw of a model-free run, from its one seed.
//!
//! * iteration `t` of a run with seed `s` uses `seed_t = iteration_seed(s, t)`;
//! * Algorithm 1 at `seed_t` draws its perturbation directions from stream [`DIRECTIONS`]
//!   of `seed_t`, rolls out the K perturbations with seed [`k_rollouts`]`(seed_t)` and the
//!   Sigma perturbations with [`sigma_rollouts`]`(seed_t)` (the `±` pairs of antithetic
//!   smoothing share them: common random numbers);
//! * model-free IPO rolls out with `seed_t` itself;
//! * a rollout batch with seed `b` is the engine's (`lqc_sim::STREAMS` in words).

/// The stream of `lqc_sim::stream_rng(seed_t, ·)` that Algorithm 1's directions come from.
pub const DIRECTIONS: u64 = u64::MAX;

/// The seed of iteration `t` (SplitMix64 of the master seed and `t`).
pub fn iteration_seed(seed: u64, t: usize) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(t as u64 + 1));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The rollout seed of Algorithm 1's K perturbations at `seed_t`.
pub fn k_rollouts(seed_t: u64) -> u64 {
    seed_t.wrapping_mul(2).wrapping_add(1)
}

/// The rollout seed of Algorithm 1's Sigma perturbations at `seed_t`.
pub fn sigma_rollouts(seed_t: u64) -> u64 {
    seed_t.wrapping_mul(2).wrapping_add(2)
}

/// The whole scheme in words, for the records of runs (`settings.rng`, `spec.json`).
pub fn description() -> String {
    format!(
        "iteration t uses SplitMix64(seed, t); Algorithm 1 draws directions from stream 2^64-1 of it and rolls out with seeds 2 s_t + 1 (K) and 2 s_t + 2 (Sigma); {}",
        lqc_sim::STREAMS
    )
}
