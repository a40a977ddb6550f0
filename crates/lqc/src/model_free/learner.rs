//! The model-free updates of Section 6, run by the one driver ([`crate::driver`]):
//!
//! * [`ModelFreeRpg`]: eq. (RPG) ([`rpg_update`]) on Algorithm 1's estimates:
//!   `K <- K - eta1 grad_K_hat S_hat^{-1}`, `Sigma <- Sigma - eta2 Sigma grad_Sigma_hat Sigma`,
//!   with Lemma 4.3's steps ([`lemma_4_3`]) from the estimate
//!   `Ĥ_K = (1-gamma) grad_Sigma_hat + tau/2 Sigma^{-1}`;
//!   or, with `gradient = critic`, on the blocks of the [`Critic`]'s LSTD-Q estimate:
//!   `Ĥ_K = H_uu`, `Ê_K = H_uu K - H_ux`, `K <- K - 2 eta1 Ê_K`,
//!   `Sigma <- Sigma - eta2/(1-gamma) (Sigma Ĥ_K Sigma - tau/2 Sigma)` (the exact update's
//!   form), Lemma 4.3's steps from `Ĥ_K`;
//! * [`ModelFreeIpo`]: eq. (IPO) on the LSTD-Q estimate of the Q-function:
//!   `K' = H_uu^{-1} H_ux`, `Sigma' = tau/2 H_uu^{-1}` ([`ipo_covariance`]).
//!
//! Both see `&mut dyn Environment` and the [`Objective`] only.

use super::critic::{Critic, MIN_TRANSITIONS_PER_FEATURE};
use super::estimator::estimate_gradients;
use super::lstdq::{lstdq, QFunction};
use super::{
    CancelToken, EntropyMode, Environment, Objective, PolicyBatch, RolloutRequest, RolloutStats,
};
use crate::algorithms::{ipo_covariance, rpg_update, Iterate, RpgDirection, Step, Update};
use crate::error::{AlgorithmError, SettingsError};
use crate::linalg::{cholesky_lower, eigenvalues_sym, inverse_spd, mul, norm_2};
use crate::policy::GaussianPolicy;
use crate::settings::{Gradient, IpoCritic, ModelFreeIpoSettings, ModelFreeRpgSettings};
use crate::theory::lemma_4_3;
use faer::{Mat, MatRef};

/// `m` rollouts of the behaviour policy `N(-K x, explore Sigma)` of the current policy
/// with their transitions (the data of LSTD-Q), and the mean of their discounted soft
/// costs (exact entropy mean): with `explore = 1` the learner's estimate of the policy's
/// cost, else the behaviour policy's.
#[allow(clippy::too_many_arguments)]
pub(super) fn behaviour_transitions(
    env: &mut (dyn Environment + '_),
    policy: &GaussianPolicy,
    explore: f64,
    m: usize,
    horizon: usize,
    seed: u64,
    objective: Objective,
    cancel: &CancelToken,
) -> Result<(RolloutStats, f64), AlgorithmError> {
    let mut L = cholesky_lower(policy.Sigma())
        .ok_or(AlgorithmError::NotPositiveDefinite { what: "Sigma" })?;
    if explore != 1.0 {
        L *= faer::Scale(explore.sqrt());
    }
    let stats = env.rollout(&RolloutRequest {
        policies: PolicyBatch::Shared {
            K: policy.K(),
            L: L.as_ref(),
        },
        rollouts: m,
        horizon,
        seed,
        objective,
        entropy: EntropyMode::Exact,
        want_S: false,
        want_transitions: true,
        cancel,
    })?;
    if cancel.is_cancelled() {
        return Err(AlgorithmError::Interrupted);
    }
    let estimated_cost = stats.costs.iter().sum::<f64>() / stats.costs.len() as f64;
    Ok((stats, estimated_cost))
}

/// `m` rounded up to whole batches of an environment with a fixed batch size (a
/// Gymnasium vector environment's `num_envs`): the learners that keep every transition
/// (certainty equivalence, a replayed critic) keep every rollout such an environment
/// simulates anyway, instead of discarding the rest of the last batch.
pub(super) fn whole_batches(env: &(dyn Environment + '_), m: usize) -> usize {
    match env.batch_size() {
        Some(b) if b > 0 => m.div_ceil(b) * b,
        _ => m,
    }
}

/// A model-free RPG's step sizes: fixed (`eta1`, `eta2`) or Lemma 4.3's times `scale`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Steps {
    pub(super) eta1: Option<f64>,
    pub(super) eta2: Option<f64>,
    pub(super) scale: f64,
}

impl Steps {
    fn of(s: &ModelFreeRpgSettings) -> Self {
        Self {
            eta1: s.eta1,
            eta2: s.eta2,
            scale: s.step_scale,
        }
    }
}

/// Lemma 4.3's step sizes from an estimate of `||H_K||` at `Sigma`, or the fixed ones of
/// `s`, times `s.scale`.
#[allow(non_snake_case)]
fn lemma_steps(s: Steps, objective: Objective, h: f64, Sigma: faer::MatRef<'_, f64>) -> (f64, f64) {
    let smin = eigenvalues_sym(Sigma)
        .and_then(|e| e.first().copied())
        .unwrap_or(0.0);
    let lemma = lemma_4_3(
        h.max(f64::MIN_POSITIVE),
        smin,
        objective.gamma,
        objective.tau,
    );
    (
        s.eta1.unwrap_or(s.scale * lemma.eta1),
        s.eta2.unwrap_or(s.scale * lemma.eta2),
    )
}

/// Eq. (RPG) on estimates of the gradients (Algorithm 1's, REINFORCE's): `H_hat =
/// (1-gamma) g_Sigma + tau/2 Sigma^{-1}` for Lemma 4.3's steps (times `decay`),
/// `G_K = g_K S_hat^{-1}` (`grad_K C = 2 E_K S`), `D_Sigma = Sigma g_Sigma Sigma`, at most
/// `sigma_halvings` halvings of the Sigma step.
#[allow(non_snake_case)]
pub(super) fn rpg_on_estimate(
    policy: &GaussianPolicy,
    est: &super::GradientEstimate,
    objective: Objective,
    steps: Steps,
    decay: f64,
    sigma_halvings: usize,
) -> Result<Step, AlgorithmError> {
    let (g, tau) = (objective.gamma, objective.tau);
    let Sig_inv =
        inverse_spd(policy.Sigma()).ok_or(AlgorithmError::NotPositiveDefinite { what: "Sigma" })?;
    let H_hat = est.grad_Sigma.as_ref() * faer::Scale(1.0 - g) + Sig_inv * faer::Scale(0.5 * tau);
    let (eta1, eta2) = lemma_steps(steps, objective, norm_2(H_hat.as_ref()), policy.Sigma());
    let Sinv = inverse_spd(est.S.as_ref()).ok_or(AlgorithmError::NotPositiveDefinite {
        what: "the estimate of S",
    })?;
    let S = policy.Sigma();
    let direction = RpgDirection {
        G_K: mul(est.grad_K.as_ref(), Sinv.as_ref()),
        D_Sigma: mul(mul(S, est.grad_Sigma.as_ref()).as_ref(), S),
        sigma_divisor: 1.0,
    };
    let (next, halvings) = rpg_update(
        policy,
        &direction,
        eta1 * decay,
        eta2 * decay,
        sigma_halvings,
    )?;
    Ok(Step {
        eta1: Some(eta1 * decay),
        eta2: Some(eta2 * decay * 0.5f64.powi(halvings as i32)),
        sigma_halvings: halvings,
        estimated_cost: Some(est.cost),
        ..Step::to(next)
    })
}

/// Batches of `warmup` rollouts the first update adds at most while the critic holds
/// fewer than [`MIN_TRANSITIONS_PER_FEATURE`] transitions a feature.
const MAX_WARMUP_BATCHES: usize = 1000;

/// How a replayed critic collects its data: `warmup` rollouts at the first update,
/// `rollouts` at every `every`-th later one, of the behaviour policy
/// `N(-K x, explore Sigma)`, old data down-weighted by `forget` each time.
#[derive(Clone, Copy, Debug)]
struct Replay {
    warmup: usize,
    rollouts: usize,
    forget: f64,
    every: usize,
    explore: f64,
}

/// Fresh rollouts of the current policy into `critic` (created at the first call, with
/// `warmup` rollouts and as many more batches of them as it takes to hold
/// [`MIN_TRANSITIONS_PER_FEATURE`] transitions a feature; later at update `t` when `t - 1`
/// is a multiple of `replay.every`), and the critic's LSTD-Q
/// estimate of the current policy's Q-function from every transition so far, with the
/// estimate of the policy's cost when rollouts ran (`None` otherwise): their mean cost
/// when they were the policy's own, else the critic's value of the policy at their
/// initial states ([`critic_cost`]). The estimate's own failure (a singular system:
/// too few or too little varied transitions) is the inner `Err`, for the caller to
/// decide; a failure of the rollouts is the outer one.
#[allow(clippy::type_complexity)]
fn replayed_q_function(
    critic: &mut Option<Critic>,
    env: &mut (dyn Environment + '_),
    at: &Iterate<'_>,
    replay: Replay,
    horizon: usize,
    objective: Objective,
) -> Result<(Result<QFunction, AlgorithmError>, Option<f64>), AlgorithmError> {
    let first = critic.is_none();
    let critic = critic.get_or_insert_with(|| Critic::new(env.state_dim(), env.action_dim()));
    let mut estimated_cost = None;
    let mut initial = None;
    if first || (at.t - 1).is_multiple_of(replay.every) {
        let m = whole_batches(
            env,
            if first {
                replay.warmup
            } else {
                replay.rollouts
            },
        );
        let (stats, cost) = behaviour_transitions(
            env,
            at.policy,
            replay.explore,
            m,
            horizon,
            at.seed,
            objective,
            at.cancel,
        )?;
        if replay.forget > 0.0 {
            critic.forget(replay.forget);
        }
        critic.add(&stats.transitions);
        estimated_cost = Some(cost);
        if replay.explore != 1.0 {
            initial = stats.transitions.first().map(|t| t.0.clone());
        }
        // The warm-up goes on until the critic can be used (short rollouts, as in the early
        // stages of annealing, or many features), a batch of `warmup` rollouts at a time.
        let mut batch = 0;
        while first && !critic.has_enough_data() && batch < MAX_WARMUP_BATCHES {
            batch += 1;
            let seed = super::iteration_seed(at.seed, batch);
            let (stats, _) = behaviour_transitions(
                env,
                at.policy,
                replay.explore,
                m,
                horizon,
                seed,
                objective,
                at.cancel,
            )?;
            critic.add(&stats.transitions);
        }
    }
    let q = if critic.has_enough_data() {
        critic.q_function(at.policy.K(), at.policy.Sigma(), objective)
    } else {
        Err(AlgorithmError::NotEnoughData {
            transitions: critic.transitions(),
            needed: MIN_TRANSITIONS_PER_FEATURE * critic.features() as f64,
            features: critic.features(),
        })
    };
    // Exploring rollouts cost what the behaviour policy costs: the estimate of the
    // policy's own cost is the critic's, at the initial states just seen.
    if let Some(X0) = initial {
        estimated_cost = q
            .as_ref()
            .ok()
            .map(|q| critic_cost(q, at.policy, X0.as_ref(), objective));
    }
    Ok((q, estimated_cost))
}

/// The cost of `N(-K x, Sigma)` from the initial states `X0` (columns) by its Q-function
/// `Q(x, u) = z^T Theta z + c` (`z = (x, u)`): the mean over `X0` of
/// `J(x) = E_u Q(x, u) + tau l = x^T M^T Theta M x + tr(Theta_uu Sigma) + c + tau l`
/// with `M = [I; -K]` and `l = -(k + k log 2 pi + log det Sigma) / 2` (the TD equation's
/// soft value, [`Critic`]).
fn critic_cost(
    q: &QFunction,
    policy: &GaussianPolicy,
    X0: MatRef<'_, f64>,
    objective: Objective,
) -> f64 {
    let (K, Sigma) = (policy.K(), policy.Sigma());
    let (n, k) = (K.ncols(), K.nrows());
    let M = Mat::from_fn(n + k, n, |i, j| {
        if i < n {
            if i == j {
                1.0
            } else {
                0.0
            }
        } else {
            -K[(i - n, j)]
        }
    });
    let P = mul(mul(M.transpose(), q.Theta.as_ref()).as_ref(), M.as_ref());
    let Theta_uu = q.Theta.as_ref().submatrix(n, n, k, k);
    let trace: f64 = (0..k)
        .flat_map(|i| (0..k).map(move |j| (i, j)))
        .map(|(i, j)| Theta_uu[(i, j)] * Sigma[(j, i)])
        .sum();
    let logdet: f64 = match crate::linalg::logdet_spd(Sigma) {
        Some(v) => v,
        None => return f64::NAN,
    };
    let ell = -0.5 * (k as f64 * (1.0 + (2.0 * std::f64::consts::PI).ln()) + logdet);
    let m = X0.ncols().max(1) as f64;
    let quad: f64 = (0..X0.ncols())
        .map(|j| {
            let x = X0.col(j);
            (0..n)
                .flat_map(|a| (0..n).map(move |b| (a, b)))
                .map(|(a, b)| x[a] * P[(a, b)] * x[b])
                .sum::<f64>()
        })
        .sum::<f64>()
        / m;
    quad + trace + q.c + objective.tau * ell
}

/// Model-free RPG (Algorithm 1 estimates in eq. (RPG)).
#[derive(Clone, Debug)]
pub struct ModelFreeRpg {
    settings: ModelFreeRpgSettings,
    horizon: usize,
    objective: Objective,
    /// Updates made so far.
    t: usize,
    /// The critic's data (`gradient = critic`), from the first update on.
    critic: Option<Critic>,
}

impl ModelFreeRpg {
    /// The learner for `objective` with validated `settings` (the horizon resolved for
    /// `objective.gamma`).
    pub fn new(
        settings: ModelFreeRpgSettings,
        objective: Objective,
    ) -> Result<Self, SettingsError> {
        let settings = settings.validated(objective.gamma)?;
        Ok(Self {
            horizon: settings.horizon.expect("resolved by validated"),
            settings,
            objective,
            t: 0,
            critic: None,
        })
    }

    /// The settings in force (horizon resolved).
    pub fn settings(&self) -> &ModelFreeRpgSettings {
        &self.settings
    }

    /// The critic's step: fresh rollouts of the current policy into the critic, its
    /// Q-function for the current policy, and eq. (RPG) in the exact update's form with
    /// `Ĥ_K = H_uu`, `Ê_K = H_uu K - H_ux`.
    #[allow(non_snake_case)]
    fn critic_step(
        &mut self,
        env: &mut (dyn Environment + '_),
        at: &Iterate<'_>,
    ) -> Result<Step, AlgorithmError> {
        let (s, policy) = (&self.settings, at.policy);
        let Gradient::Critic(c) = &s.gradient else {
            unreachable!("the critic's step")
        };
        let (q, estimated_cost) = replayed_q_function(
            &mut self.critic,
            env,
            at,
            Replay {
                warmup: c.critic_warmup,
                rollouts: c.critic_rollouts,
                forget: c.critic_forget,
                every: c.critic_every,
                explore: c.critic_explore.unwrap_or(crate::settings::DEFAULT_EXPLORE),
            },
            self.horizon,
            self.objective,
        )?;
        // An estimate not usable yet keeps the policy; the next update has more data.
        let keep = |cause: crate::Kept, note: String| Step {
            estimated_cost,
            kept: Some(crate::KeptPolicy::because(cause, note)),
            ..Step::to(policy.clone())
        };
        let q = match q {
            Ok(q) => q,
            Err(e) => return Ok(keep(crate::Kept::of(&e), e.to_string())),
        };
        let H = q.H_uu();
        let E = mul(H.as_ref(), policy.K()) - q.H_ux();
        if eigenvalues_sym(H.as_ref())
            .and_then(|e| e.first().copied())
            .is_none_or(|m| m <= 0.0)
        {
            return Ok(keep(crate::Kept::NotPositiveDefinite, format!(
                "the critic's estimate of H_K = R + gamma B^T P_K B from {} transitions is not positive definite",
                self.critic.as_ref().map_or(0.0, Critic::transitions)
            )));
        }
        self.t += 1;
        let (g, tau) = (self.objective.gamma, self.objective.tau);
        let (eta1, eta2) = lemma_steps(
            Steps::of(s),
            self.objective,
            norm_2(H.as_ref()),
            policy.Sigma(),
        );
        let S = policy.Sigma();
        let mut D = mul(mul(S, H.as_ref()).as_ref(), S);
        D -= S.to_owned() * faer::Scale(0.5 * tau);
        let direction = RpgDirection {
            G_K: E * faer::Scale(2.0),
            D_Sigma: D,
            sigma_divisor: 1.0 - g,
        };
        let (next, sigma_halvings) = rpg_update(policy, &direction, eta1, eta2, s.sigma_halvings)?;
        Ok(Step {
            eta1: Some(eta1),
            eta2: Some(eta2 * 0.5f64.powi(sigma_halvings as i32)),
            sigma_halvings,
            estimated_cost,
            ..Step::to(next)
        })
    }
}

impl Update<dyn Environment + '_> for ModelFreeRpg {
    fn name(&self) -> &'static str {
        "rpg"
    }

    #[allow(non_snake_case)]
    fn step(
        &mut self,
        env: &mut (dyn Environment + '_),
        at: &Iterate<'_>,
    ) -> Result<Step, AlgorithmError> {
        let (s, policy) = (&self.settings, at.policy);
        let z = match &s.gradient {
            Gradient::Critic(_) => return self.critic_step(env, at),
            Gradient::ZerothOrder(z) => z,
        };
        let est = estimate_gradients(
            env,
            self.objective,
            policy.K(),
            policy.Sigma(),
            z.rollouts,
            self.horizon,
            z.radius,
            z.smoothing,
            z.entropy,
            at.seed,
            at.cancel,
        )?;
        self.t += 1;
        let decay = z
            .decay_after
            .map_or(1.0, |T| (T as f64 / self.t as f64).min(1.0));
        rpg_on_estimate(
            policy,
            &est,
            self.objective,
            Steps::of(s),
            decay,
            s.sigma_halvings,
        )
    }
}

/// Model-free IPO: an LSTD-Q estimate of the Q-function (over every transition so far,
/// or on the update's own rollouts), then eq. (IPO).
#[derive(Clone, Debug)]
pub struct ModelFreeIpo {
    settings: ModelFreeIpoSettings,
    horizon: usize,
    objective: Objective,
    /// The replayed critic's data, from the first update on.
    critic: Option<Critic>,
}

impl ModelFreeIpo {
    /// The learner for `objective` with validated `settings` (the horizon resolved for
    /// `objective.gamma`).
    pub fn new(
        settings: ModelFreeIpoSettings,
        objective: Objective,
    ) -> Result<Self, SettingsError> {
        let settings = settings.validated(objective.gamma)?;
        Ok(Self {
            horizon: settings.horizon.expect("resolved by validated"),
            settings,
            objective,
            critic: None,
        })
    }

    /// The settings in force (horizon resolved).
    pub fn settings(&self) -> &ModelFreeIpoSettings {
        &self.settings
    }
}

/// Eq. (IPO) on an estimated Q-function: `K' = H_uu^{-1} H_ux`, `Sigma' = tau/2 H_uu^{-1}`;
/// `None` when the estimate of `H_uu` is not positive definite.
#[allow(non_snake_case)]
fn ipo_on(q: &QFunction, tau: f64) -> Option<GaussianPolicy> {
    let Hinv = inverse_spd(q.H_uu().as_ref())?;
    let K = mul(Hinv.as_ref(), q.H_ux().as_ref());
    let Sigma = ipo_covariance(Hinv, tau);
    Some(GaussianPolicy::from_parts_unchecked(K, Sigma))
}

impl Update<dyn Environment + '_> for ModelFreeIpo {
    fn name(&self) -> &'static str {
        "ipo"
    }

    #[allow(non_snake_case)]
    fn step(
        &mut self,
        env: &mut (dyn Environment + '_),
        at: &Iterate<'_>,
    ) -> Result<Step, AlgorithmError> {
        let policy = at.policy;
        let tau = self.objective.tau;
        match &self.settings.critic {
            IpoCritic::OnPolicy(o) => {
                let (stats, estimated_cost) = behaviour_transitions(
                    env,
                    policy,
                    1.0,
                    o.rollouts,
                    self.horizon,
                    at.seed,
                    self.objective,
                    at.cancel,
                )?;
                let q = lstdq(
                    &stats.transitions,
                    policy.K(),
                    policy.Sigma(),
                    self.objective,
                    at.cancel,
                )?;
                let next = ipo_on(&q, tau).ok_or(AlgorithmError::NotPositiveDefinite {
                    what:
                        "the LSTD-Q estimate of H_uu = R + gamma B^T P_K B (more rollouts needed)",
                })?;
                Ok(Step {
                    estimated_cost: Some(estimated_cost),
                    ..Step::to(next)
                })
            }
            IpoCritic::Replayed(r) => {
                let replay = Replay {
                    warmup: r.warmup,
                    rollouts: r.rollouts,
                    forget: r.forget,
                    every: 1,
                    explore: r.explore.unwrap_or(crate::settings::DEFAULT_EXPLORE),
                };
                let (q, estimated_cost) = replayed_q_function(
                    &mut self.critic,
                    env,
                    at,
                    replay,
                    self.horizon,
                    self.objective,
                )?;
                // An estimate not usable yet keeps the policy; the next update has more data.
                let (next, kept) = match q.as_ref().map(|q| ipo_on(q, tau)) {
                    Ok(Some(next)) => (next, None),
                    Ok(None) => (
                        policy.clone(),
                        Some(crate::KeptPolicy::because(
                            crate::Kept::NotPositiveDefinite,
                            format!(
                                "the estimate of H_uu = R + gamma B^T P_K B from {} transitions is not positive definite",
                                self.critic.as_ref().map_or(0.0, Critic::transitions)
                            ),
                        )),
                    ),
                    Err(e) => (
                        policy.clone(),
                        Some(crate::KeptPolicy::because(crate::Kept::of(e), e)),
                    ),
                };
                Ok(Step {
                    estimated_cost,
                    kept,
                    ..Step::to(next)
                })
            }
        }
    }
}

/// A replayed critic as a learner's data ([`super::EnvLearner::take_data`]).
fn take_critic(critic: &mut Option<Critic>) -> Option<super::LearnerData> {
    critic
        .take()
        .map(|c| super::LearnerData(super::KeptData::Critic(Box::new(c))))
}

/// Start from a replayed critic handed on ([`super::EnvLearner::give_data`]).
fn give_critic(critic: &mut Option<Critic>, data: super::LearnerData) {
    if let super::LearnerData(super::KeptData::Critic(c)) = data {
        *critic = Some(*c);
    }
}

impl super::EnvLearner for ModelFreeRpg {
    fn take_data(&mut self) -> Option<super::LearnerData> {
        take_critic(&mut self.critic)
    }
    fn give_data(&mut self, data: super::LearnerData) {
        give_critic(&mut self.critic, data)
    }
}

impl super::EnvLearner for ModelFreeIpo {
    fn take_data(&mut self) -> Option<super::LearnerData> {
        take_critic(&mut self.critic)
    }
    fn give_data(&mut self, data: super::LearnerData) {
        give_critic(&mut self.critic, data)
    }
}

/// The bytes a replayed critic holds on a system with `n` states and `k` actions: its sums
/// (`D^2`, `D D_x` and a `D^2` system, `D = (n+k)(n+k+1)/2 + 1` features) and a batch of
/// `m` rollouts' transitions of `l` steps.
fn replayed_bytes(m: usize, n: f64, k: f64, l: f64) -> f64 {
    let d = (n + k) * (n + k + 1.0) / 2.0 + 1.0;
    let dx = n * (n + 1.0) / 2.0 + 1.0;
    8.0 * (3.0 * d * d + d * dx + m as f64 * l * (2.0 * n + k + 1.0))
}

/// A tagged variant's name from the keys given: `given[key]` must be one of `names`.
fn variant<'a>(
    given: &'a serde_json::Map<String, serde_json::Value>,
    key: &str,
    names: &[&str],
) -> Result<Option<&'a str>, SettingsError> {
    let Some(g) = given.get(key) else {
        return Ok(None);
    };
    match g.as_str() {
        Some(v) if names.contains(&v) => Ok(Some(v)),
        _ => {
            let quoted: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
            Err(SettingsError::Malformed(format!(
                "{key} = {}: expected {}",
                crate::error::cut(&g.to_string()),
                quoted.join(" or ")
            )))
        }
    }
}

impl crate::Learner for ModelFreeRpgSettings {
    const NAME: &'static str = "model-free-rpg";
    const KIND: crate::Kind = crate::Kind::ModelFree;
    const SUMMARY: &'static str = "Model-free RPG: eq. (RPG) on Algorithm 1's zeroth-order estimates of E_K and H_K, or (gradient = critic) on an LSTD-Q critic's.";

    /// `gradient` picks the estimator first, with its defaults: `{"gradient": "critic",
    /// "critic_rollouts": 20}` is a critic with 20 rollouts, and a key of the other
    /// estimator is refused.
    fn select(
        &mut self,
        given: &serde_json::Map<String, serde_json::Value>,
    ) -> Result<(), SettingsError> {
        match variant(given, "gradient", &["zeroth-order", "critic"])? {
            Some("zeroth-order") => self.gradient = Gradient::ZerothOrder(Default::default()),
            Some(_) => self.gradient = Gradient::Critic(Default::default()),
            None => {}
        }
        Ok(())
    }

    fn validated(self, gamma: f64) -> Result<Self, SettingsError> {
        ModelFreeRpgSettings::validated(self, gamma)
    }

    fn default_iterations(&self) -> usize {
        match self.gradient {
            Gradient::Critic(_) => crate::settings::CRITIC_RPG_ITERATIONS,
            Gradient::ZerothOrder(_) => crate::settings::MODEL_FREE_RPG_ITERATIONS,
        }
    }

    fn rollouts(&self) -> usize {
        match &self.gradient {
            Gradient::ZerothOrder(z) => z.rollouts,
            Gradient::Critic(c) => c.critic_rollouts,
        }
    }

    fn horizon(&self) -> Option<usize> {
        self.horizon
    }

    /// Four batches of `m` (`±` perturbations of K and of Sigma; two with one-point
    /// smoothing), or the critic's fresh rollouts every `critic_every` updates.
    fn state_steps_per_iteration(&self, horizon: usize) -> f64 {
        match &self.gradient {
            Gradient::Critic(c) => {
                c.critic_rollouts as f64 / c.critic_every as f64 * horizon as f64
            }
            Gradient::ZerothOrder(z) => {
                let batches = if z.smoothing == super::Smoothing::OnePoint {
                    2.0
                } else {
                    4.0
                };
                batches * z.rollouts as f64 * horizon as f64
            }
        }
    }

    /// Four perturbed copies of every rollout's `(K, L)` and a dozen state and action
    /// batches; the critic its sums and a batch of transitions.
    fn memory_bytes(&self, n: usize, k: usize, horizon: usize) -> f64 {
        let (n, k, l) = (n as f64, k as f64, horizon as f64);
        match &self.gradient {
            Gradient::Critic(c) => replayed_bytes(c.critic_rollouts.max(c.critic_warmup), n, k, l),
            Gradient::ZerothOrder(z) => {
                let m = z.rollouts as f64;
                8.0 * m * (4.0 * (k * n + k * k) + 12.0 * (n + k))
            }
        }
    }

    /// An unset critic's behaviour covariance is the policy's own
    /// ([`crate::settings::ANNEALED_EXPLORE`]); a set one stays.
    fn annealed(mut self) -> Self {
        if let Gradient::Critic(c) = &mut self.gradient {
            c.critic_explore
                .get_or_insert(crate::settings::ANNEALED_EXPLORE);
        }
        self
    }

    fn model_free_update(
        &self,
        objective: Objective,
    ) -> Option<Result<(crate::learner::ModelFreeUpdate, Self), AlgorithmError>> {
        crate::learner::built(ModelFreeRpg::new(self.clone(), objective), |l| {
            l.settings().clone()
        })
    }
}

impl crate::Learner for ModelFreeIpoSettings {
    const NAME: &'static str = "model-free-ipo";
    const KIND: crate::Kind = crate::Kind::ModelFree;
    const SUMMARY: &'static str = "Model-free IPO: eq. (IPO) on an LSTD-Q estimate of the Q-function, replayed over every transition so far or on-policy.";

    /// `critic` picks the estimate first, with its defaults.
    fn select(
        &mut self,
        given: &serde_json::Map<String, serde_json::Value>,
    ) -> Result<(), SettingsError> {
        match variant(given, "critic", &["replayed", "on-policy"])? {
            Some("replayed") => self.critic = IpoCritic::Replayed(Default::default()),
            Some(_) => self.critic = IpoCritic::OnPolicy(Default::default()),
            None => {}
        }
        Ok(())
    }

    fn validated(self, gamma: f64) -> Result<Self, SettingsError> {
        ModelFreeIpoSettings::validated(self, gamma)
    }

    fn default_iterations(&self) -> usize {
        match self.critic {
            IpoCritic::Replayed(_) => crate::settings::REPLAYED_IPO_ITERATIONS,
            IpoCritic::OnPolicy(_) => crate::settings::MODEL_FREE_IPO_ITERATIONS,
        }
    }

    fn rollouts(&self) -> usize {
        ModelFreeIpoSettings::rollouts(self)
    }

    fn horizon(&self) -> Option<usize> {
        self.horizon
    }

    fn state_steps_per_iteration(&self, horizon: usize) -> f64 {
        ModelFreeIpoSettings::rollouts(self) as f64 * horizon as f64
    }

    /// Every transition of its rollouts and the LSTD-Q system (`D^2` twice, and `D` a
    /// transition while accumulating); a replayed critic its sums and a batch.
    fn memory_bytes(&self, n: usize, k: usize, horizon: usize) -> f64 {
        let (n, k, l) = (n as f64, k as f64, horizon as f64);
        match &self.critic {
            IpoCritic::Replayed(r) => replayed_bytes(r.rollouts.max(r.warmup), n, k, l),
            IpoCritic::OnPolicy(o) => {
                let d = (n + k) * (n + k + 1.0) / 2.0 + 1.0;
                let m = o.rollouts as f64;
                8.0 * (m * l * (2.0 * n + k + 1.0)
                    + 2.0 * d * d
                    + 3.0 * 256.0 * d
                    + 12.0 * m * (n + k))
            }
        }
    }

    /// LSTD-Q's system grows as `(n + k)^4`: a note from about 1e11 multiply-adds an
    /// update on.
    fn cost_note(&self, n: usize, k: usize, horizon: usize) -> Option<String> {
        let m = ModelFreeIpoSettings::rollouts(self);
        let (features, bytes, work) = super::lstdq_size(n, k, m as f64 * horizon as f64);
        (work >= 1e11).then(|| {
            format!(
                "note: model-free IPO estimates {features} Q-function features by LSTD-Q (n + k = {}): \
                 a {:.2} GB system and ~{work:.1e} multiply-adds an iteration, growing as (n + k)^4 \
                 (--algorithm rpg: as (n + k)^2 a sample)",
                n + k,
                bytes / 1e9
            )
        })
    }

    /// An unset replayed critic's behaviour covariance is the policy's own
    /// ([`crate::settings::ANNEALED_EXPLORE`]); a set one stays.
    fn annealed(mut self) -> Self {
        if let IpoCritic::Replayed(r) = &mut self.critic {
            r.explore.get_or_insert(crate::settings::ANNEALED_EXPLORE);
        }
        self
    }

    fn model_free_update(
        &self,
        objective: Objective,
    ) -> Option<Result<(crate::learner::ModelFreeUpdate, Self), AlgorithmError>> {
        crate::learner::built(ModelFreeIpo::new(self.clone(), objective), |l| {
            l.settings().clone()
        })
    }
}
