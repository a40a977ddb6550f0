//! The reference rollout loop over environments that are not the built-in system: a
//! fixed batch size (a vector environment's `num_envs`), episodes that terminate, and
//! environments that return non-finite values or fail.
#![allow(non_snake_case)]

use faer::{Mat, MatRef};
use lqc_sim::{
    EntropyMode, EnvError, Environment, LinearSystem, Objective, PolicyBatch, ReferenceSimulator,
    RolloutRequest,
};

/// `x' = 0.5 x + u`, cost `x^2 + u^2`, `x_0 ~ N(0, 1)`, no noise (n = k = 1).
fn scalar_system() -> ReferenceSimulator {
    let one = Mat::<f64>::identity(1, 1);
    let half = &one * faer::Scale(0.5);
    let W = Mat::<f64>::zeros(1, 1);
    let s = LinearSystem::new(
        half.as_ref(),
        one.as_ref(),
        one.as_ref(),
        one.as_ref(),
        W.as_ref(),
        one.as_ref(),
    )
    .unwrap();
    ReferenceSimulator::new(s).unwrap()
}

/// A wrapper that changes one behaviour of the scalar system at a time.
struct Wrapped {
    inner: ReferenceSimulator,
    batch: Option<usize>,
    /// Rollout `j` terminates at step `end[j]` (if any).
    end: Option<Vec<usize>>,
    /// `(rollout, step)` whose next state becomes NaN.
    nan_at: Option<(usize, usize)>,
    t: usize,
    resets: Vec<usize>,
    flags: Vec<bool>,
}

impl Wrapped {
    fn new() -> Self {
        Self {
            inner: scalar_system(),
            batch: None,
            end: None,
            nan_at: None,
            t: 0,
            resets: Vec::new(),
            flags: Vec::new(),
        }
    }
}

impl Environment for Wrapped {
    fn state_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn batch_size(&self) -> Option<usize> {
        self.batch
    }
    fn reset(&mut self, m: usize, seed: u64) -> Result<Mat<f64>, EnvError> {
        self.t = 0;
        self.resets.push(m);
        self.inner.reset(m, seed)
    }
    fn step(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
    ) -> Result<(Mat<f64>, Vec<f64>), EnvError> {
        let (mut Xn, c) = self.inner.step(X, U)?;
        if let Some((j, t)) = self.nan_at {
            if t == self.t {
                Xn[(0, j)] = f64::NAN;
            }
        }
        if let Some(end) = &self.end {
            self.flags = (0..X.ncols()).map(|j| end[j] == self.t).collect();
        }
        self.t += 1;
        Ok((Xn, c))
    }
    fn terminated(&self) -> Option<&[bool]> {
        self.end.as_ref().map(|_| self.flags.as_slice())
    }
    fn samples(&self) -> u64 {
        self.inner.samples()
    }
}

fn request<'a>(K: &'a Mat<f64>, L: &'a Mat<f64>, m: usize, horizon: usize) -> RolloutRequest<'a> {
    RolloutRequest {
        policies: PolicyBatch::Shared {
            K: K.as_ref(),
            L: L.as_ref(),
        },
        rollouts: m,
        horizon,
        seed: 9,
        objective: Objective {
            gamma: 0.9,
            tau: 0.5,
        },
        entropy: EntropyMode::Exact,
        want_S: true,
        want_transitions: true,
        cancel: lqc_sim::CancelToken::never(),
    }
}

fn policy() -> (Mat<f64>, Mat<f64>) {
    (faer::mat![[0.2]], faer::mat![[0.3]])
}

/// A batch size of 7 runs 20 rollouts as three resets of 7 and keeps 20 of the 21; the
/// mean cost agrees with one batch of 20000 within 5 standard errors.
#[test]
fn a_fixed_batch_size_runs_consecutive_batches_and_keeps_the_requested_rollouts() {
    let (K, L) = policy();
    let mut env = Wrapped {
        batch: Some(7),
        ..Wrapped::new()
    };
    let stats = env.rollout(&request(&K, &L, 20, 5)).unwrap();
    assert_eq!(env.resets, vec![7, 7, 7]);
    assert_eq!(stats.costs.len(), 20);
    assert_eq!(env.samples(), 21 * 5);
    let kept: usize = stats.transitions.iter().map(|t| t.0.ncols()).sum();
    assert_eq!(kept, 20 * 5);

    let mean_se = |v: &[f64]| {
        let m = v.len() as f64;
        let mean = v.iter().sum::<f64>() / m;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m - 1.0);
        (mean, (var / m).sqrt())
    };
    let mut batched = Wrapped {
        batch: Some(700),
        ..Wrapped::new()
    };
    let (a, sa) = mean_se(&batched.rollout(&request(&K, &L, 20_000, 30)).unwrap().costs);
    let (b, sb) = mean_se(
        &Wrapped::new()
            .rollout(&request(&K, &L, 20_000, 30))
            .unwrap()
            .costs,
    );
    assert!(
        (a - b).abs() < 5.0 * (sa * sa + sb * sb).sqrt(),
        "{a} ± {sa} against {b} ± {sb}"
    );
}

/// Rollout `j` terminates at step `j`: its cost is the sum through step `j` only (the
/// same as a run of horizon `j + 1`), and its transitions stop before the terminal one.
#[test]
fn a_terminated_rollout_stops_accruing_cost_and_transitions() {
    let (K, L) = policy();
    let (m, horizon) = (4, 6);
    let mut env = Wrapped {
        end: Some((0..m).collect()),
        ..Wrapped::new()
    };
    let stats = env.rollout(&request(&K, &L, m, horizon)).unwrap();
    for j in 0..m {
        let short = Wrapped::new().rollout(&request(&K, &L, m, j + 1)).unwrap();
        assert!(
            (stats.costs[j] - short.costs[j]).abs() <= 1e-12 * short.costs[j].abs(),
            "rollout {j}: {} against {}",
            stats.costs[j],
            short.costs[j]
        );
    }
    // Rollout j contributes transitions at steps 0..j (the terminal step j is dropped).
    let kept: usize = stats.transitions.iter().map(|t| t.0.ncols()).sum();
    assert_eq!(kept, (0..m).sum::<usize>());
}

/// A NaN state is an error naming the rollout and the step, never a NaN cost.
#[test]
fn a_non_finite_state_names_the_rollout_and_the_step() {
    let (K, L) = policy();
    let mut env = Wrapped {
        nan_at: Some((3, 2)),
        ..Wrapped::new()
    };
    let err = env.rollout(&request(&K, &L, 5, 6)).err().unwrap();
    assert!(
        matches!(
            err,
            EnvError::NonFinite {
                what: "state",
                rollout: 3,
                step: 2,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(
        err.to_string().contains("rollout 3 at step 2 (from 0)"),
        "{err}"
    );
}

/// States of the wrong shape from `reset` are an error that says what was expected.
#[test]
fn a_wrong_shape_from_reset_is_an_error() {
    struct Short(ReferenceSimulator);
    impl Environment for Short {
        fn state_dim(&self) -> usize {
            1
        }
        fn action_dim(&self) -> usize {
            1
        }
        fn reset(&mut self, m: usize, seed: u64) -> Result<Mat<f64>, EnvError> {
            self.0.reset(m - 1, seed)
        }
        fn step(
            &mut self,
            X: MatRef<'_, f64>,
            U: MatRef<'_, f64>,
        ) -> Result<(Mat<f64>, Vec<f64>), EnvError> {
            self.0.step(X, U)
        }
        fn samples(&self) -> u64 {
            0
        }
    }
    let (K, L) = policy();
    let err = Short(scalar_system())
        .rollout(&request(&K, &L, 5, 3))
        .err()
        .unwrap();
    assert!(err.to_string().contains("expected 1×5"), "{err}");
}
