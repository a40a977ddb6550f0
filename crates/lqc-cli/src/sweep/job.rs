//! One job: build its problem, run it through the same path as `lqc train`,
//! `lqc model-free` or `lqc transfer`, and return its run file. A job that cannot start
//! or fails is a run file too (`stop.reason` `"error"` or `"failed"`, with the message), so
//! the sweep goes on and the table says what happened.

use lqc::settings::ModelFreeSettings;
use lqc::theory::RhoChoice;
use lqc::{GaussNewton, GaussianPolicy, Ipo, Lqc, Observer, Rpg, Stop, Update};
use serde_json::{json, Value};

use super::spec::{model_free_tagged, Job, ProblemSpec, TransferSettings};
use crate::commands::{model_free, train, transfer};
use crate::error::CliResult;

/// The problem of a job.
pub fn problem(spec: &ProblemSpec) -> Result<Lqc, String> {
    match spec {
        ProblemSpec::Generated { .. } => {
            let rs = spec.random_spec().expect("a generated problem");
            lqc::random_problem(&rs).map_err(|e| {
                format!(
                    "problem n = {}, k = {}, seed = {}: {e}",
                    rs.n, rs.k, rs.seed
                )
            })
        }
        ProblemSpec::File {
            path, gamma, tau, ..
        } => {
            let mut p = crate::input::load_problem(path).map_err(|e| e.message)?;
            if let Some(g) = gamma {
                p = p.with_gamma(*g).map_err(|e| e.to_string())?;
            }
            if let Some(t) = tau {
                p = p.with_tau(*t).map_err(|e| e.to_string())?;
            }
            Ok(p)
        }
    }
}

/// The problem as a run file names it: the `lqc generate` command, or the file.
fn describe(spec: &ProblemSpec) -> String {
    match (spec, spec.random_spec()) {
        (_, Some(rs)) => {
            let tau = rs.tau.map_or("sigma_min(R)".to_string(), |t| t.to_string());
            format!(
                "lqc generate --n {} --k {} --seed {} --gamma {} --tau {tau} --noise {} --a-scale {}",
                rs.n, rs.k, rs.seed, rs.gamma, rs.noise, rs.a_scale
            )
        }
        (ProblemSpec::File { path, .. }, None) => path.display().to_string(),
        (ProblemSpec::Generated { .. }, None) => {
            unreachable!("a generated problem has a RandomSpec")
        }
    }
}

/// The exact update of a train job.
fn update(algorithm: &str, settings: &Value) -> Result<Box<dyn Update>, String> {
    fn from<T: serde::de::DeserializeOwned>(v: &Value) -> Result<T, String> {
        serde_json::from_value(v.clone()).map_err(|e| e.to_string())
    }
    Ok(match algorithm {
        "rpg" => {
            let s: lqc::RpgSettings = from(settings)?;
            Box::new(Rpg::new(s).map_err(|e| e.to_string())?)
        }
        "ipo" => Box::new(Ipo),
        "gauss-newton" => {
            let s: lqc::GaussNewtonSettings = from(settings)?;
            Box::new(GaussNewton::new(s).map_err(|e| e.to_string())?)
        }
        other => return Err(format!("{other} is not a train algorithm")),
    })
}

/// The run file of a job that did not run (or not to the end): why.
fn error_run(job: &Job, message: String) -> Value {
    json!({
        "algorithm": job.run.algorithm,
        "settings": job.run.settings,
        "iterations": [],
        "stop": {"reason": "error", "message": message},
    })
}

/// What a job computed, before it is a run file. The run file (tens of thousands of small
/// JSON values) is built by [`Computed::into_json`] on the thread that collects results,
/// not on the job's: freed there, those values fragmented the job thread's heap and made
/// the next job's kernels run 2.5x slower (BENCHMARKS.md, "Sweeps").
pub enum Computed {
    /// A train run and its settings object.
    Trained(train::Trained, Value),
    /// A model-free run, its driver settings and its problem's description.
    Learned(model_free::Learned, String),
    /// A transfer and its settings object.
    Transferred(Box<lqc::transfer::TransferOutcome>, Value),
    /// The job could not run: why.
    Error(String),
    /// A stop request interrupted it: not done.
    Interrupted,
}

impl Computed {
    /// The job's run file (`None` if interrupted), with its `job` object.
    pub fn into_json(self, job: &Job) -> CliResult<Option<Value>> {
        let mut value = match self {
            Computed::Interrupted => return Ok(None),
            Computed::Trained(t, s) => t.json(s)?,
            Computed::Learned(l, name) => l.json(&job.run.settings, &name)?,
            Computed::Transferred(out, s) => transfer::run_value(&out, s)?,
            Computed::Error(message) => error_run(job, message),
        };
        value["job"] =
            json!({"id": job.id, "keys": job.keys, "problem": job.problem, "run": job.run});
        Ok(Some(value))
    }
}

/// Run `job`, reporting each iterate to `observer`.
pub fn compute(job: &Job, observer: &mut dyn Observer) -> Computed {
    let interrupted = |stop: &Stop| *stop == Stop::Interrupted;
    let p = match problem(&job.problem) {
        Ok(p) => p,
        Err(e) => return Computed::Error(e),
    };
    let spec = &job.run;
    let name = describe(&job.problem);
    let stopped = |e: &lqc::AlgorithmError| matches!(e, lqc::AlgorithmError::Interrupted);
    match spec.algorithm.as_str() {
        "rpg" | "ipo" | "gauss-newton" => {
            let mut u = match update(&spec.algorithm, &spec.algorithm_settings) {
                Ok(u) => u,
                Err(e) => return Computed::Error(e),
            };
            let init = GaussianPolicy::paper_initial(&p);
            match train::learn(&p, u.as_mut(), init, &spec.settings, spec.anneal, observer) {
                Ok(t) if interrupted(&t.run.stop) => Computed::Interrupted,
                Ok(t) => {
                    let s = train::settings_json(
                        &spec.settings,
                        &name,
                        Value::String(train::PAPER_INITIAL.into()),
                        spec.algorithm_settings.clone(),
                    );
                    Computed::Trained(t, s)
                }
                Err(train::Failure::Optimal(e)) => Computed::Error(e.to_string()),
                Err(train::Failure::Run(e)) if stopped(&e) => Computed::Interrupted,
                Err(train::Failure::Run(e)) => Computed::Error(format!(
                    "the initial policy K0 = 0.01: {e}{}",
                    train::anneal_hint(&e).replace("--anneal", "anneal = true")
                )),
            }
        }
        "model-free-rpg" | "model-free-ipo" => {
            let tagged = model_free_tagged(&spec.algorithm, &spec.algorithm_settings);
            let settings: ModelFreeSettings = match serde_json::from_value(tagged) {
                Ok(s) => s,
                Err(e) => return Computed::Error(e.to_string()),
            };
            let init = GaussianPolicy::paper_initial(&p);
            match model_free::learn(&p, &settings, init, &spec.settings, spec.anneal, observer) {
                Ok(l) if interrupted(&l.run.stop) => Computed::Interrupted,
                Ok(l) => Computed::Learned(l, name),
                Err(e) if stopped(&e) => Computed::Interrupted,
                Err(e) => Computed::Error(e.to_string()),
            }
        }
        "transfer" => {
            let t: TransferSettings = match serde_json::from_value(spec.algorithm_settings.clone())
            {
                Ok(t) => t,
                Err(e) => return Computed::Error(e.to_string()),
            };
            let perturbation: lqc::Perturbation = match t.perturb.parse() {
                Ok(x) => x,
                Err(e) => return Computed::Error(format!("perturb = {:?}: {e}", t.perturb)),
            };
            let target = match lqc::perturb(&p, perturbation, t.perturb_seed) {
                Ok(x) => x,
                Err(e) => return Computed::Error(format!("perturb: {e}")),
            };
            match lqc::transfer(&p, &target, &spec.settings, observer, RhoChoice::Best) {
                Ok(out) if interrupted(&out.run.stop) => Computed::Interrupted,
                Ok(out) => {
                    let mut s = serde_json::to_value(&spec.settings).expect("settings serialize");
                    s["problem"] = Value::String(name);
                    s["perturb"] = Value::String(t.perturb.clone());
                    s["seed"] = json!(t.perturb_seed);
                    s["initial_policy"] = Value::String("the source optimum (K*, Sigma*)".into());
                    Computed::Transferred(Box::new(out), s)
                }
                Err(e) => Computed::Error(e.to_string()),
            }
        }
        other => Computed::Error(format!("unknown algorithm {other}")),
    }
}
