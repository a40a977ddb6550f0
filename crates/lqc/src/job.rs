//! THE entry point. A [`Job`] says what runs — the [`Algorithm`] with its settings, the
//! driver's [`RunSettings`], whether to anneal and where to start — and [`learn`] runs it
//! on a [`Source`] (the model itself, or an environment): it builds the update, chooses
//! annealing and drives it. Every front end (the `lqc` commands, sweep jobs, the
//! experiments, Python) parses its input into a `Job` and calls [`learn`]; none of them
//! names a learner. Adding a learner is one file and one [`Algorithm`] variant.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::algorithms::{GaussNewton, Ipo, Rpg, Update};
use crate::anneal::{self, AnnealSettings};
use crate::driver::{self as driver, Observer, Run, RunSettings};
use crate::error::{AlgorithmError, SettingsError};
use crate::model_free::{
    CertaintyEquivalence, Environment, ModelFreeCeSettings, ModelFreeIpo, ModelFreeRpg, Objective,
    Simulator, CE_ITERATIONS,
};
use crate::optimal::solve_optimal_without_radius;
use crate::policy::GaussianPolicy;
use crate::problem::Lqc;
use crate::settings::{
    GaussNewtonSettings, Gradient, IpoCritic, IpoSettings, ModelFreeIpoSettings,
    ModelFreeRpgSettings, RpgSettings, CRITIC_RPG_ITERATIONS, EXACT_ITERATIONS,
    MODEL_FREE_IPO_ITERATIONS, MODEL_FREE_RPG_ITERATIONS, REPLAYED_IPO_ITERATIONS,
    TRANSFER_ITERATIONS,
};
use crate::transfer::{transfer_run, TransferReport};

/// Settings of a transfer (Section 6): IPO on the target from the source's optimum, and
/// Theorem 6.1's closeness bound at `rho`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransferSettings {
    /// `rho` of Theorem 6.1; `None`: the one maximizing the threshold.
    pub rho: Option<f64>,
}

/// The algorithm of a job and its settings, serialized with its name as the tag
/// `algorithm` (`{"algorithm": "rpg", "step": "lemma", ...}`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "algorithm", rename_all = "kebab-case")]
pub enum Algorithm {
    /// Exact RPG, eq. (RPG).
    Rpg(RpgSettings),
    /// Exact IPO, eq. (IPO).
    Ipo(IpoSettings),
    /// Gauss–Newton with `Sigma = sigma I` fixed, eq. (7.1).
    GaussNewton(GaussNewtonSettings),
    /// IPO on the job's problem from the optimum of a source problem ([`Init::OptimumOf`]),
    /// with Theorem 6.1's bound.
    Transfer(TransferSettings),
    /// Model-free RPG (Algorithm 1's or a critic's estimates in eq. (RPG)).
    ModelFreeRpg(ModelFreeRpgSettings),
    /// Model-free IPO (LSTD-Q, then eq. (IPO)).
    ModelFreeIpo(ModelFreeIpoSettings),
    /// Certainty equivalence: least squares for `A, B, Q, R, W` from every transition so
    /// far, then Theorem 2.1 on the estimated problem.
    ModelFreeCe(ModelFreeCeSettings),
}

impl Algorithm {
    /// The library's defaults of the algorithm named `name` (`"rpg"`, `"ipo"`,
    /// `"gauss-newton"`, `"transfer"`, `"model-free-rpg"`, `"model-free-ipo"`).
    pub fn default_for(name: &str) -> Result<Self, SettingsError> {
        Ok(match name {
            "rpg" => Self::Rpg(RpgSettings::default()),
            "ipo" => Self::Ipo(IpoSettings::default()),
            "gauss-newton" => Self::GaussNewton(GaussNewtonSettings::default()),
            "transfer" => Self::Transfer(TransferSettings::default()),
            "model-free-rpg" => Self::ModelFreeRpg(ModelFreeRpgSettings::default()),
            "model-free-ipo" => Self::ModelFreeIpo(ModelFreeIpoSettings::default()),
            "model-free-ce" => Self::ModelFreeCe(ModelFreeCeSettings::default()),
            other => {
                return Err(SettingsError::Unknown {
                    setting: "algorithm",
                    value: other.to_string(),
                    expected: Self::NAMES,
                })
            }
        })
    }

    /// Every algorithm's name, as [`Algorithm::default_for`] takes them.
    pub const NAMES: &'static str =
        "rpg, ipo, gauss-newton, transfer, model-free-rpg, model-free-ipo or model-free-ce";

    /// The algorithm's tag (`"model-free-rpg"`, ...).
    pub fn tag(&self) -> &'static str {
        match self {
            Self::Rpg(_) => "rpg",
            Self::Ipo(_) => "ipo",
            Self::GaussNewton(_) => "gauss-newton",
            Self::Transfer(_) => "transfer",
            Self::ModelFreeRpg(_) => "model-free-rpg",
            Self::ModelFreeIpo(_) => "model-free-ipo",
            Self::ModelFreeCe(_) => "model-free-ce",
        }
    }

    /// Whether the algorithm learns from an environment (it never sees the model).
    pub fn is_model_free(&self) -> bool {
        matches!(
            self,
            Self::ModelFreeRpg(_) | Self::ModelFreeIpo(_) | Self::ModelFreeCe(_)
        )
    }

    /// The default number of updates.
    pub fn default_iterations(&self) -> usize {
        match self {
            Self::Rpg(_) | Self::Ipo(_) | Self::GaussNewton(_) => EXACT_ITERATIONS,
            Self::Transfer(_) => TRANSFER_ITERATIONS,
            Self::ModelFreeRpg(s) if matches!(s.gradient, Gradient::Critic(_)) => {
                CRITIC_RPG_ITERATIONS
            }
            Self::ModelFreeRpg(_) => MODEL_FREE_RPG_ITERATIONS,
            Self::ModelFreeIpo(s) => match s.critic {
                IpoCritic::Replayed(_) => REPLAYED_IPO_ITERATIONS,
                IpoCritic::OnPolicy(_) => MODEL_FREE_IPO_ITERATIONS,
            },
            Self::ModelFreeCe(_) => CE_ITERATIONS,
        }
    }

    /// The default driver settings: the default number of updates; gradient norms are
    /// recorded in exact runs only (a model-free run's exact evaluator only reports).
    pub fn default_run(&self) -> RunSettings {
        RunSettings {
            record_gradients: !self.is_model_free(),
            ..RunSettings::with_iterations(self.default_iterations())
        }
    }

    /// Check every setting; a model-free learner's horizon is resolved for discount
    /// `gamma`.
    pub fn validated(self, gamma: f64) -> Result<Self, SettingsError> {
        Ok(match self {
            Self::Rpg(s) => {
                s.validate()?;
                Self::Rpg(s)
            }
            Self::GaussNewton(s) => {
                s.validate()?;
                Self::GaussNewton(s)
            }
            Self::Transfer(s) => {
                if let Some(r) = s.rho {
                    crate::settings::positive("rho", r)?;
                }
                Self::Transfer(s)
            }
            Self::ModelFreeRpg(s) => Self::ModelFreeRpg(s.validated(gamma)?),
            Self::ModelFreeIpo(s) => Self::ModelFreeIpo(s.validated(gamma)?),
            Self::ModelFreeCe(s) => Self::ModelFreeCe(s.validated(gamma)?),
            ipo @ Self::Ipo(_) => ipo,
        })
    }

    /// The settings of an annealed run's stages: a replayed critic's unset behaviour
    /// covariance is the policy's own ([`crate::settings::ANNEALED_EXPLORE`]); a set one
    /// stays.
    pub(crate) fn annealed(mut self) -> Self {
        use crate::settings::ANNEALED_EXPLORE;
        match &mut self {
            Self::ModelFreeIpo(s) => {
                if let IpoCritic::Replayed(r) = &mut s.critic {
                    r.explore.get_or_insert(ANNEALED_EXPLORE);
                }
            }
            Self::ModelFreeRpg(s) => {
                if let Gradient::Critic(c) = &mut s.gradient {
                    c.critic_explore.get_or_insert(ANNEALED_EXPLORE);
                }
            }
            _ => {}
        }
        self
    }

    /// Rollouts of one model-free update (0 for exact algorithms).
    pub fn rollouts(&self) -> usize {
        match self {
            Self::ModelFreeRpg(s) => match &s.gradient {
                Gradient::ZerothOrder(z) => z.rollouts,
                Gradient::Critic(c) => c.critic_rollouts,
            },
            Self::ModelFreeIpo(s) => s.rollouts(),
            Self::ModelFreeCe(s) => s.rollouts,
            _ => 0,
        }
    }

    /// The rollout length of a model-free learner (`None` for exact algorithms, and
    /// before validation: the default rule).
    pub fn horizon(&self) -> Option<usize> {
        match self {
            Self::ModelFreeRpg(s) => s.horizon,
            Self::ModelFreeIpo(s) => s.horizon,
            Self::ModelFreeCe(s) => s.horizon,
            _ => None,
        }
    }

    /// State-steps simulated by one model-free update with rollouts of `horizon` steps, on
    /// average (a replayed critic's warm-up aside): RPG's four batches of `m` (`±`
    /// perturbations of K and of Sigma; two with one-point smoothing), the critic's fresh
    /// rollouts every `critic_every` updates, IPO's one batch; 0 for exact algorithms.
    pub fn state_steps_per_iteration(&self, horizon: usize) -> f64 {
        use crate::model_free::Smoothing;
        match self {
            Self::ModelFreeRpg(s) => match &s.gradient {
                Gradient::Critic(c) => {
                    c.critic_rollouts as f64 / c.critic_every as f64 * horizon as f64
                }
                Gradient::ZerothOrder(z) => {
                    let batches = if z.smoothing == Smoothing::OnePoint {
                        2.0
                    } else {
                        4.0
                    };
                    batches * z.rollouts as f64 * horizon as f64
                }
            },
            Self::ModelFreeIpo(s) => match &s.critic {
                IpoCritic::Replayed(r) => r.rollouts as f64 * horizon as f64,
                IpoCritic::OnPolicy(o) => o.rollouts as f64 * horizon as f64,
            },
            Self::ModelFreeCe(s) => s.rollouts as f64 * horizon as f64,
            _ => 0.0,
        }
    }

    /// An upper estimate of the bytes one model-free update holds at once on a system
    /// with `n` states and `k` actions (in `f64`, so that no product of user sizes
    /// overflows): RPG keeps four perturbed copies of every rollout's `(K, L)` and a dozen
    /// state and action batches; IPO keeps every transition of its rollouts and the
    /// LSTD-Q system (`D = (n+k)(n+k+1)/2 + 1` features: `D^2` twice, and `D` a transition
    /// while accumulating); the critic its sums and a batch of transitions. 0 for exact
    /// algorithms.
    pub fn memory_bytes(&self, n: usize, k: usize, horizon: usize) -> f64 {
        let (n, k, l) = (n as f64, k as f64, horizon as f64);
        let d = (n + k) * (n + k + 1.0) / 2.0 + 1.0;
        // A replayed critic: its sums (D^2, D D_x and a D^2 system) and a batch of `m`
        // rollouts' transitions.
        let replayed = |m: usize| {
            let dx = n * (n + 1.0) / 2.0 + 1.0;
            8.0 * (3.0 * d * d + d * dx + m as f64 * l * (2.0 * n + k + 1.0))
        };
        match self {
            Self::ModelFreeRpg(s) => match &s.gradient {
                Gradient::Critic(c) => replayed(c.critic_rollouts.max(c.critic_warmup)),
                Gradient::ZerothOrder(z) => {
                    let m = z.rollouts as f64;
                    8.0 * m * (4.0 * (k * n + k * k) + 12.0 * (n + k))
                }
            },
            Self::ModelFreeIpo(s) => match &s.critic {
                IpoCritic::Replayed(r) => replayed(r.rollouts.max(r.warmup)),
                IpoCritic::OnPolicy(o) => {
                    let m = o.rollouts as f64;
                    8.0 * (m * l * (2.0 * n + k + 1.0)
                        + 2.0 * d * d
                        + 3.0 * 256.0 * d
                        + 12.0 * m * (n + k))
                }
            },
            Self::ModelFreeCe(s) => {
                // The rollouts' transitions and the fits' sums ((n+k)^2 + n(n+k) + n^2
                // and D^2 with D ~ (n^2 + k^2)/2 cost features).
                let m = s.rollouts as f64;
                let p = n * (n + 1.0) / 2.0 + k * (k + 1.0) / 2.0;
                8.0 * (m * l * (2.0 * n + k + 1.0) + 3.0 * (n + k) * (n + k) + 2.0 * p * p)
            }
            _ => 0.0,
        }
    }

    /// These settings with the keys of `given` replaced, checked as the settings' own
    /// deserializer checks them, and every key known: the one rule by which the sweep's
    /// `[[run]]` keys and Python's keyword settings override a default. A model-free RPG's
    /// `gradient` key picks its estimator first (with that estimator's defaults), so
    /// `{"gradient": "critic", "critic_rollouts": 20}` is a critic with 20 rollouts and a
    /// key of the other estimator is refused. `known_elsewhere` lists keys the caller takes
    /// itself (named in the error, never applied here).
    pub fn with_settings(
        &self,
        given: &serde_json::Map<String, serde_json::Value>,
        known_elsewhere: &[&str],
    ) -> Result<Self, SettingsError> {
        use serde_json::Value;
        let mut start = self.clone();
        // A flattened variant's tag picks the variant first, with its defaults.
        let tag = |key: &str, g: &Value, expected: &str| {
            SettingsError::Malformed(format!("{key} = {g}: expected {expected}"))
        };
        match &mut start {
            Self::ModelFreeRpg(s) => {
                if let Some(g) = given.get("gradient") {
                    s.gradient = match g.as_str() {
                        Some("zeroth-order") => Gradient::ZerothOrder(Default::default()),
                        Some("critic") => Gradient::Critic(Default::default()),
                        _ => return Err(tag("gradient", g, "\"zeroth-order\" or \"critic\"")),
                    };
                }
            }
            Self::ModelFreeIpo(s) => {
                if let Some(g) = given.get("critic") {
                    s.critic = match g.as_str() {
                        Some("replayed") => IpoCritic::Replayed(Default::default()),
                        Some("on-policy") => IpoCritic::OnPolicy(Default::default()),
                        _ => return Err(tag("critic", g, "\"replayed\" or \"on-policy\"")),
                    };
                }
            }
            _ => {}
        }
        let mut v = serde_json::to_value(&start).expect("settings serialize");
        let Value::Object(fields) = &mut v else {
            unreachable!("settings serialize to an object")
        };
        for (key, value) in given {
            if key == "algorithm" || !fields.contains_key(key) {
                let mut known: Vec<&str> = fields
                    .keys()
                    .map(String::as_str)
                    .filter(|k| *k != "algorithm")
                    .chain(known_elsewhere.iter().copied())
                    .collect();
                known.sort_unstable();
                known.dedup();
                return Err(SettingsError::Malformed(format!(
                    "unknown setting `{key}` for algorithm {} (known: {})",
                    self.tag(),
                    known.join(", ")
                )));
            }
            fields.insert(key.clone(), value.clone());
        }
        serde_json::from_value(v)
            .map_err(|e| SettingsError::Malformed(format!("algorithm {}: {e}", self.tag())))
    }

    /// The exact update of an exact algorithm (`None` for the model-free ones and for a
    /// transfer, which [`learn`] runs itself).
    fn exact_update(&self) -> Result<Option<Box<dyn Update<Lqc> + Send>>, SettingsError> {
        Ok(match self {
            Self::Rpg(s) => Some(Box::new(Rpg::new(s.clone())?)),
            Self::Ipo(_) => Some(Box::new(Ipo)),
            Self::GaussNewton(s) => Some(Box::new(GaussNewton::new(s.clone())?)),
            _ => None,
        })
    }

    /// The model-free learner of a model-free algorithm for `objective`, and the
    /// algorithm with its settings in force (horizon resolved).
    pub(crate) fn model_free_learner(
        &self,
        objective: Objective,
    ) -> Result<(crate::model_free::BoxedLearner, Algorithm), AlgorithmError> {
        Ok(match self {
            Self::ModelFreeRpg(s) => {
                let l = ModelFreeRpg::new(s.clone(), objective)?;
                let resolved = Self::ModelFreeRpg(l.settings().clone());
                (Box::new(l), resolved)
            }
            Self::ModelFreeIpo(s) => {
                let l = ModelFreeIpo::new(s.clone(), objective)?;
                let resolved = Self::ModelFreeIpo(l.settings().clone());
                (Box::new(l), resolved)
            }
            Self::ModelFreeCe(s) => {
                let l = CertaintyEquivalence::new(s.clone(), objective)?;
                let resolved = Self::ModelFreeCe(l.settings().clone());
                (Box::new(l), resolved)
            }
            other => {
                return Err(SettingsError::Malformed(format!(
                    "algorithm {} needs the model, not an environment",
                    other.tag()
                ))
                .into())
            }
        })
    }
}

/// Where a job starts.
#[derive(Clone, Debug, Default)]
pub enum Init {
    /// The paper's `K0 = 0.01` (every entry), `Sigma0 = I` (Section 7).
    #[default]
    Paper,
    /// A given policy.
    Policy(GaussianPolicy),
    /// The optimum (Theorem 2.1) of another problem: a transfer's source.
    OptimumOf(Arc<Lqc>),
}

impl Init {
    /// The initial policy on a system with `n` states and `k` actions (the optimum of a
    /// source problem is computed here).
    fn policy(&self, n: usize, k: usize) -> Result<GaussianPolicy, AlgorithmError> {
        Ok(match self {
            Init::Paper => GaussianPolicy::paper_initial_of(n, k),
            Init::Policy(p) => p.clone(),
            Init::OptimumOf(source) => {
                solve_optimal_without_radius(source)
                    .map_err(AlgorithmError::Optimal)?
                    .policy
            }
        })
    }
}

/// One run to make: what runs, the driver's settings, annealing, the start.
#[derive(Clone, Debug)]
pub struct Job {
    /// The algorithm and its settings.
    pub algorithm: Algorithm,
    /// The driver's settings (stopping rules, seed, cancellation token).
    pub run: RunSettings,
    /// Discount annealing ([`crate::anneal`]): start from any policy. `None`: the start
    /// must have finite cost.
    pub anneal: Option<AnnealSettings>,
    /// The initial policy.
    pub init: Init,
}

impl Job {
    /// `algorithm` with its default driver settings, no annealing, the paper's start.
    pub fn new(algorithm: Algorithm) -> Self {
        Self {
            run: algorithm.default_run(),
            algorithm,
            anneal: None,
            init: Init::Paper,
        }
    }
}

/// What a job learns from.
pub enum Source<'a> {
    /// A known problem: exact algorithms use the model; model-free ones learn from its
    /// simulator ([`Simulator`], the fast engine) and the problem only reports exact
    /// errors.
    Problem(&'a Lqc),
    /// Any environment (a user's simulator, a Python object, Gymnasium), for model-free
    /// algorithms.
    Environment {
        /// The environment.
        env: &'a mut dyn Environment,
        /// The cost being minimized (`gamma`, `tau`).
        objective: Objective,
        /// The problem behind `env`, when known: exact costs and normalized errors for the
        /// record only.
        reference: Option<&'a Lqc>,
    },
}

/// A finished (or stopped) job.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The run: its history, final policy, stop and (annealed) stages.
    pub run: Run,
    /// The algorithm with the settings in force (a model-free horizon resolved).
    pub algorithm: Algorithm,
    /// A transfer's optima and Theorem 6.1's bound.
    pub transfer: Option<Box<TransferReport>>,
}

/// Run `job` on `source`, reporting each recorded iterate to `observer`: THE entry point.
///
/// Exact algorithms need [`Source::Problem`]. With [`Job::anneal`], a start that is not
/// stabilizing runs through stages of smaller discount first (a stabilizing one gives the
/// same run as without). Errors before the first iterate (bad settings, a start of the
/// wrong shape or, without annealing, not stabilizing, a problem without optimum) are
/// `Err`; later failures and cancellation end the run with its [`crate::Stop`].
pub fn learn(
    source: Source<'_>,
    job: &Job,
    observer: &mut dyn Observer,
) -> Result<Outcome, AlgorithmError> {
    job.run.validate()?;
    if let Some(a) = &job.anneal {
        a.validate()?;
    }
    match source {
        Source::Problem(problem) if !job.algorithm.is_model_free() => {
            crate::parallel::for_run_size(problem.n(), || learn_exact(problem, job, observer))
        }
        Source::Problem(problem) => {
            let mut env = Simulator::new(problem);
            let objective = Objective {
                gamma: problem.gamma(),
                tau: problem.tau(),
            };
            learn_model_free(&mut env, objective, Some(problem), job, observer)
        }
        Source::Environment {
            env,
            objective,
            reference,
        } => learn_model_free(env, objective, reference, job, observer),
    }
}

fn learn_exact(
    problem: &Lqc,
    job: &Job,
    observer: &mut dyn Observer,
) -> Result<Outcome, AlgorithmError> {
    let algorithm = job.algorithm.clone().validated(problem.gamma())?;
    let init = job.init.policy(problem.n(), problem.k())?;
    if let Algorithm::Transfer(t) = &algorithm {
        let Init::OptimumOf(from) = &job.init else {
            return Err(SettingsError::Malformed(
                "a transfer starts from the optimum of its source problem (Init::OptimumOf)".into(),
            )
            .into());
        };
        if job.anneal.is_some() {
            return Err(SettingsError::Malformed(
                "a transfer starts from the source optimum: annealing does not apply".into(),
            )
            .into());
        }
        let (report, run) = transfer_run(from, problem, &job.run, observer, t.rho)?;
        return Ok(Outcome {
            run,
            algorithm,
            transfer: Some(Box::new(report)),
        });
    }
    let mut update = algorithm
        .exact_update()?
        .expect("an exact algorithm has an exact update");
    let run = match &job.anneal {
        Some(a) => anneal::exact(problem, update.as_mut(), init, &job.run, a, observer)?,
        None => {
            let optimum = solve_optimal_without_radius(problem).map_err(AlgorithmError::Optimal)?;
            driver::run(
                problem,
                update.as_mut(),
                init,
                optimum.cost,
                &job.run,
                observer,
            )?
        }
    };
    Ok(Outcome {
        run,
        algorithm,
        transfer: None,
    })
}

fn learn_model_free(
    env: &mut dyn Environment,
    objective: Objective,
    reference: Option<&Lqc>,
    job: &Job,
    observer: &mut dyn Observer,
) -> Result<Outcome, AlgorithmError> {
    crate::parallel::for_model_free_batch(job.algorithm.rollouts(), || {
        learn_model_free_sized(env, objective, reference, job, observer)
    })
}

fn learn_model_free_sized(
    env: &mut dyn Environment,
    objective: Objective,
    reference: Option<&Lqc>,
    job: &Job,
    observer: &mut dyn Observer,
) -> Result<Outcome, AlgorithmError> {
    if !job.algorithm.is_model_free() {
        return Err(SettingsError::Malformed(format!(
            "algorithm {} needs the model, not an environment",
            job.algorithm.tag()
        ))
        .into());
    }
    let init = match &job.init {
        Init::Paper => None,
        other => Some(other.policy(env.state_dim(), env.action_dim())?),
    };
    let (run, algorithm) = anneal::on_env(
        env,
        objective,
        &job.algorithm,
        init,
        &job.run,
        reference,
        job.anneal.as_ref(),
        observer,
    )?;
    Ok(Outcome {
        run,
        algorithm,
        transfer: None,
    })
}
