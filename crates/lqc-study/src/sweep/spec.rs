//! A sweep spec (TOML or JSON) and its job list: the cross product of the problem grid
//! (generated problems and/or problem files) with each `[[run]]` and its own grid axes.
//! A list anywhere is a grid axis. Every job is resolved in full — the library's
//! settings with every default filled in — and its id is a hash of that resolution, so
//! reordering the spec, or writing a default out, changes no id.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use lqc::Algorithm;
use lqc::RunSettings;
use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};
use sha2::{Digest, Sha256};

use lqc_io::error::{UserError, UserResult};

/// Keys of the generator (`lqc generate`), in their column order.
pub const GENERATOR_KEYS: [&str; 7] = ["n", "k", "seed", "gamma", "tau", "noise", "a_scale"];

/// The algorithms of a `[[run]]`: `lqc train`'s, `lqc model-free`'s (prefixed), `transfer`.
pub const ALGORITHMS: [&str; 6] = [
    "rpg",
    "ipo",
    "gauss-newton",
    "model-free-rpg",
    "model-free-ipo",
    "transfer",
];

/// Bumped when the meaning of a resolved job changes (old run files are then re-run).
const FORMAT: &str = "lqc-sweep-1";

/// Where a job's problem comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ProblemSpec {
    /// `lqc generate`'s random problem; `tau: None` is `sigma_min(R)`.
    Generated {
        /// States.
        n: usize,
        /// Actions.
        k: usize,
        /// The generator's seed.
        seed: u64,
        /// Discount.
        gamma: f64,
        /// Entropy weight (`None`: `sigma_min(R)`).
        tau: Option<f64>,
        /// Noise covariance `W = noise I`.
        noise: f64,
        /// `A` rescaled by this factor.
        a_scale: f64,
    },
    /// A problem file, its content's SHA-256 (an edited file is a new job), and the
    /// spec's `gamma`/`tau` if it sets them.
    File {
        /// The problem file.
        path: PathBuf,
        /// SHA-256 of its content.
        sha256: String,
        /// The spec's discount, if it sets one.
        gamma: Option<f64>,
        /// The spec's entropy weight, if it sets one.
        tau: Option<f64>,
    },
}

impl ProblemSpec {
    /// The generator's parameters of a generated problem (`None` for a file).
    pub fn random_spec(&self) -> Option<lqc::RandomSpec> {
        match *self {
            ProblemSpec::Generated {
                n,
                k,
                seed,
                gamma,
                tau,
                noise,
                a_scale,
            } => Some(lqc::RandomSpec {
                gamma,
                tau,
                noise,
                a_scale,
                ..lqc::RandomSpec::new(n, k, seed)
            }),
            ProblemSpec::File { .. } => None,
        }
    }
}

/// What a job runs: the algorithm, the driver's settings and the algorithm's, resolved.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// One of [`ALGORITHMS`].
    pub algorithm: String,
    /// Start with discount annealing (`--anneal`).
    pub anneal: bool,
    /// The driver's settings.
    pub settings: RunSettings,
    /// The algorithm's settings, as the library's struct serializes (for transfer:
    /// `perturb` and `perturb_seed`).
    pub algorithm_settings: Value,
}

/// One job: its id, its keys (the spec's values, as table columns) and what it runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Hash of the resolved problem and run.
    pub id: String,
    /// Column → value, in the sweep's column order.
    pub keys: Map<String, Value>,
    /// The problem.
    pub problem: ProblemSpec,
    /// The run.
    pub run: RunSpec,
    /// `n` and `k` of the problem (for the schedule).
    pub n: usize,
    /// Action dimension.
    pub k: usize,
}

impl Job {
    /// A rough cost for scheduling (largest first): `n^3` a step times the iterations.
    pub fn work(&self) -> f64 {
        (self.n as f64).powi(3) * self.run.settings.max_iterations.max(1) as f64
    }
}

/// How the plots group runs (`[plot]`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    /// The key with one line per value (default: `tau`, else `algorithm`, else the first
    /// varying key that is not a seed).
    pub line: Option<String>,
}

/// A parsed spec: its name, the columns of its tables, its jobs in spec order.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// `name` of the spec (default: the file's stem).
    pub name: String,
    /// The spec as read (JSON), written to `sweep.json`.
    pub source: Value,
    /// Table columns: problem keys, `algorithm`, run keys (`run_` before a problem key).
    pub columns: Vec<String>,
    /// The jobs.
    pub jobs: Vec<Job>,
    /// Plot grouping.
    pub plot: PlotSpec,
}

fn bad(spec: &Path, what: impl std::fmt::Display) -> UserError {
    UserError::input(format!("{}: {what}", spec.display()))
}

/// Read a spec file (`.toml` or `.json`) into JSON.
fn read(path: &Path) -> UserResult<Value> {
    // A regular file only, as every input of the command (a FIFO would block).
    lqc_io::npy::regular_file(path, &path.display().to_string())?;
    let text = std::fs::read_to_string(path)
        .map_err(|e| UserError::input(format!("{}: cannot read: {e}", path.display())))?;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    match ext {
        "toml" => {
            let t: toml::Value = toml::from_str(&text).map_err(|e| bad(path, e))?;
            serde_json::to_value(t).map_err(|e| bad(path, e))
        }
        "json" => serde_json::from_str(&text).map_err(|e| bad(path, e)),
        _ => Err(bad(path, "a sweep spec is a .toml or .json file")),
    }
}

/// A key's values: a list is an axis, anything else one value.
fn axis(v: &Value) -> Vec<Value> {
    match v {
        Value::Array(a) => a.clone(),
        other => vec![other.clone()],
    }
}

/// Every combination of the axes, in key order, each as key → value.
fn product(axes: &[(String, Vec<Value>)]) -> Vec<Map<String, Value>> {
    let mut out = vec![Map::new()];
    for (key, values) in axes {
        let mut next = Vec::with_capacity(out.len() * values.len());
        for base in &out {
            for v in values {
                let mut m = base.clone();
                m.insert(key.clone(), v.clone());
                next.push(m);
            }
        }
        out = next;
    }
    out
}

/// JSON with every object's keys sorted (the hashed form).
fn canonical(v: &Value) -> Value {
    match v {
        Value::Object(m) => {
            let sorted: BTreeMap<&String, Value> =
                m.iter().map(|(k, v)| (k, canonical(v))).collect();
            Value::Object(sorted.into_iter().map(|(k, v)| (k.clone(), v)).collect())
        }
        Value::Array(a) => Value::Array(a.iter().map(canonical).collect()),
        other => other.clone(),
    }
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The id of a resolved job: the first 16 hex digits of the SHA-256 of its canonical JSON.
pub fn job_id(problem: &ProblemSpec, run: &RunSpec) -> String {
    let v = canonical(&json!({"format": FORMAT, "problem": problem, "run": run}));
    sha256_hex(v.to_string().as_bytes())[..16].to_string()
}

fn number(spec: &Path, key: &str, v: &Value) -> UserResult<f64> {
    v.as_f64()
        .ok_or_else(|| bad(spec, format!("[problem] {key} = {v}: expected a number")))
}

fn count(spec: &Path, key: &str, v: &Value) -> UserResult<u64> {
    v.as_u64().ok_or_else(|| {
        bad(
            spec,
            format!("[problem] {key} = {v}: expected a non-negative integer"),
        )
    })
}

/// A problem of the grid, with its `(n, k, gamma)` (loaded once for a file).
struct Problem {
    keys: Map<String, Value>,
    spec: ProblemSpec,
    n: usize,
    k: usize,
    gamma: f64,
}

fn generated(spec_path: &Path, keys: &Map<String, Value>) -> UserResult<Problem> {
    let get = |k: &str| keys.get(k);
    let n = count(spec_path, "n", get("n").expect("n present"))? as usize;
    let k = match get("k") {
        Some(v) => count(spec_path, "k", v)? as usize,
        None => return Err(bad(spec_path, "[problem]: n without k")),
    };
    let defaults = lqc::RandomSpec::new(n, k, 0);
    let f = |key: &str, d: f64| get(key).map_or(Ok(d), |v| number(spec_path, key, v));
    let tau = match get("tau") {
        None => None,
        Some(Value::String(s)) if s == "sigma_min_R" => None,
        Some(v) => Some(number(spec_path, "tau", v)?),
    };
    let rs = lqc::RandomSpec {
        seed: get("seed").map_or(Ok(0), |v| count(spec_path, "seed", v))?,
        gamma: f("gamma", defaults.gamma)?,
        tau,
        noise: f("noise", defaults.noise)?,
        a_scale: f("a_scale", defaults.a_scale)?,
        ..defaults
    };
    rs.validate()
        .map_err(|e| bad(spec_path, format!("[problem] {e}")))?;
    Ok(Problem {
        keys: keys.clone(),
        spec: ProblemSpec::Generated {
            n,
            k,
            seed: rs.seed,
            gamma: rs.gamma,
            tau: rs.tau,
            noise: rs.noise,
            a_scale: rs.a_scale,
        },
        n,
        k,
        gamma: rs.gamma,
    })
}

fn from_file(
    spec_path: &Path,
    file: &str,
    keys: &Map<String, Value>,
    loaded: &mut BTreeMap<PathBuf, (String, lqc::Lqc)>,
) -> UserResult<Problem> {
    let base = spec_path.parent().unwrap_or(Path::new("."));
    let path = base.join(file);
    let path = std::fs::canonicalize(&path).map_err(|e| {
        bad(
            spec_path,
            format!("[problem] files: {}: {e}", path.display()),
        )
    })?;
    if !loaded.contains_key(&path) {
        let bytes = std::fs::read(&path)
            .map_err(|e| UserError::input(format!("{}: cannot read: {e}", path.display())))?;
        let problem = lqc_io::input::load_problem(&path)?;
        loaded.insert(path.clone(), (sha256_hex(&bytes), problem));
    }
    let (sha256, problem) = &loaded[&path];
    let opt = |key: &str| keys.get(key).map(|v| number(spec_path, key, v)).transpose();
    let (gamma, tau) = (opt("gamma")?, opt("tau")?);
    let mut p = problem.clone();
    if let Some(g) = gamma {
        p = p
            .with_gamma(g)
            .map_err(|e| bad(spec_path, format!("[problem] {e}")))?;
    }
    if let Some(t) = tau {
        p.with_tau(t)
            .map_err(|e| bad(spec_path, format!("[problem] {e}")))?;
    }
    let mut k = keys.clone();
    k.insert("file".into(), Value::String(file.to_string()));
    Ok(Problem {
        keys: k,
        spec: ProblemSpec::File {
            path,
            sha256: sha256.clone(),
            gamma,
            tau,
        },
        n: p.n(),
        k: p.k(),
        gamma: p.gamma(),
    })
}

/// The problems of `[problem]`: the generator grid (if `n` is given) and the files.
fn problems(spec_path: &Path, table: &Map<String, Value>) -> UserResult<Vec<Problem>> {
    for key in table.keys() {
        if key != "files" && !GENERATOR_KEYS.contains(&key.as_str()) {
            return Err(bad(
                spec_path,
                format!(
                    "[problem]: unknown key `{key}` (known: files, {})",
                    GENERATOR_KEYS.join(", ")
                ),
            ));
        }
    }
    let axes = |keys: &[&str]| -> Vec<(String, Vec<Value>)> {
        keys.iter()
            .filter_map(|k| table.get(*k).map(|v| (k.to_string(), axis(v))))
            .collect()
    };
    let mut out = Vec::new();
    if table.contains_key("n") {
        for keys in product(&axes(&GENERATOR_KEYS)) {
            out.push(generated(spec_path, &keys)?);
        }
    } else if let Some(key) = ["k", "seed", "noise", "a_scale"]
        .iter()
        .find(|k| table.contains_key(**k))
    {
        return Err(bad(
            spec_path,
            format!("[problem] {key}: a generator key needs n (and k)"),
        ));
    }
    if let Some(files) = table.get("files") {
        let mut loaded = BTreeMap::new();
        for f in axis(files) {
            let Value::String(file) = f else {
                return Err(bad(
                    spec_path,
                    format!("[problem] files: {f} is not a path"),
                ));
            };
            for keys in product(&axes(&["gamma", "tau"])) {
                out.push(from_file(spec_path, &file, &keys, &mut loaded)?);
            }
        }
    }
    if out.is_empty() {
        return Err(bad(
            spec_path,
            "[problem]: give a generator grid (n, k, ...) or files",
        ));
    }
    Ok(out)
}

/// The keys a settings struct serializes: what a spec may set on it.
fn fields(v: &impl Serialize) -> Vec<String> {
    match serde_json::to_value(v).expect("settings serialize") {
        Value::Object(m) => m.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

/// Deserialize `given` over `defaults`' serialization into `T`, after checking that every
/// given key is one of `T`'s (settings with flattened enums do not reject unknown keys).
fn overlay<T: Serialize + for<'de> Deserialize<'de>>(
    defaults: &T,
    given: &Map<String, Value>,
    known_elsewhere: &[String],
    what: &str,
) -> Result<T, String> {
    let known = fields(defaults);
    let mut v = serde_json::to_value(defaults).expect("settings serialize");
    for (key, value) in given {
        if !known.contains(key) {
            let mut all: Vec<&str> = known
                .iter()
                .chain(known_elsewhere)
                .map(String::as_str)
                .collect();
            all.sort_unstable();
            all.dedup();
            return Err(format!(
                "unknown setting `{key}` for {what} (known: {})",
                all.join(", ")
            ));
        }
        v[key] = value.clone();
    }
    serde_json::from_value(v).map_err(|e| format!("{what}: {e}"))
}

/// Resolve one run's keys into the library's settings (validated with the problem's `gamma`).
fn resolve_run(given: &Map<String, Value>, gamma: f64) -> Result<RunSpec, String> {
    let algorithm = match given.get("algorithm") {
        Some(Value::String(a)) if ALGORITHMS.contains(&a.as_str()) => a.clone(),
        Some(other) => {
            return Err(format!(
                "algorithm = {other}: expected one of {}",
                ALGORITHMS.join(", ")
            ))
        }
        None => return Err("no algorithm".into()),
    };
    let anneal = match given.get("anneal") {
        None => false,
        Some(Value::Bool(b)) => *b,
        Some(other) => return Err(format!("anneal = {other}: expected true or false")),
    };
    if anneal && algorithm == "transfer" {
        return Err("anneal applies to train and model-free runs, not transfer".into());
    }
    let run_defaults = match algorithm.as_str() {
        "rpg" | "ipo" | "gauss-newton" => {
            RunSettings::with_iterations(lqc::settings::EXACT_ITERATIONS)
        }
        "transfer" => RunSettings::with_iterations(lqc::settings::TRANSFER_ITERATIONS),
        mf => Algorithm::default_for(mf)
            .expect("a model-free algorithm")
            .default_run(),
    };
    let run_fields = fields(&run_defaults);
    let (mut for_run, mut for_algorithm) = (Map::new(), Map::new());
    for (key, value) in given {
        if key == "algorithm" || key == "anneal" {
            continue;
        }
        if run_fields.contains(key) {
            for_run.insert(key.clone(), value.clone());
        } else {
            for_algorithm.insert(key.clone(), value.clone());
        }
    }
    let what = format!("algorithm {algorithm}");
    let mut elsewhere = run_fields.clone();
    elsewhere.extend(["algorithm", "anneal"].map(String::from));
    let algorithm_settings = resolve_algorithm(&algorithm, &for_algorithm, &elsewhere, gamma)?;
    let mut settings: RunSettings = overlay(&run_defaults, &for_run, &[], &what)?;
    if algorithm.starts_with("model-free") && !for_run.contains_key("iterations") {
        // The critic's default iteration count depends on its settings (the library's rule).
        let mf: Algorithm = serde_json::from_value(tagged(&algorithm, &algorithm_settings))
            .map_err(|e| e.to_string())?;
        settings.max_iterations = mf.default_iterations();
    }
    settings.validate().map_err(|e| e.to_string())?;
    Ok(RunSpec {
        algorithm,
        anneal,
        settings,
        algorithm_settings,
    })
}

/// `{"algorithm": name, ...settings}`: the library's tagged [`Algorithm`].
pub fn tagged(algorithm: &str, settings: &Value) -> Value {
    let mut v = settings.clone();
    v["algorithm"] = Value::String(algorithm.to_string());
    v
}

/// The transfer settings of a `[[run]]`: the perturbation of the problem and its seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransferSettings {
    /// `uniform:LOW:HIGH` (as `lqc transfer --perturb`; Section 7: `uniform:0:1e-3`).
    pub perturb: String,
    /// Seed of the perturbation.
    pub perturb_seed: u64,
}

impl Default for TransferSettings {
    fn default() -> Self {
        Self {
            perturb: "uniform:0:1e-3".into(),
            perturb_seed: 0,
        }
    }
}

fn resolve_algorithm(
    algorithm: &str,
    given: &Map<String, Value>,
    elsewhere: &[String],
    gamma: f64,
) -> Result<Value, String> {
    let what = format!("algorithm {algorithm}");
    let to = |v: &dyn erased::Ser| v.json();
    Ok(match algorithm {
        "rpg" => {
            // Like `lqc train`: eta1 and eta2 are constant steps; `step` names a rule.
            let mut rest = given.clone();
            let eta = |k: &str, rest: &mut Map<String, Value>| {
                rest.remove(k)
                    .map(|v| v.as_f64().ok_or(format!("{k} = {v}: expected a number")))
                    .transpose()
            };
            let (eta1, eta2) = (eta("eta1", &mut rest)?, eta("eta2", &mut rest)?);
            let step = match rest.remove("step") {
                None => None,
                Some(Value::String(s)) => Some(s),
                Some(other) => return Err(format!("step = {other}: expected a rule name")),
            };
            let rule = lqc::StepRule::from_options(eta1, eta2, step.as_deref())
                .map_err(|e| e.to_string())?;
            let mut known: Vec<String> = elsewhere.to_vec();
            known.extend(["eta1", "eta2", "step"].map(String::from));
            let mut s: lqc::RpgSettings =
                overlay(&lqc::RpgSettings::default(), &rest, &known, &what)?;
            s.step = rule;
            s.validate().map_err(|e| e.to_string())?;
            to(&s)
        }
        "ipo" => to(&overlay(
            &lqc::IpoSettings::default(),
            given,
            elsewhere,
            &what,
        )?),
        "gauss-newton" => {
            let s: lqc::GaussNewtonSettings = overlay(
                &lqc::GaussNewtonSettings::default(),
                given,
                elsewhere,
                &what,
            )?;
            s.validate().map_err(|e| e.to_string())?;
            to(&s)
        }
        "transfer" => to(&overlay(
            &TransferSettings::default(),
            given,
            elsewhere,
            &what,
        )?),
        mf => {
            // model-free-rpg | model-free-ipo: the library's tagged settings, without the tag.
            let defaults = Algorithm::default_for(mf).expect("a model-free algorithm");
            let s: Algorithm = overlay(&defaults, given, elsewhere, &what)?;
            s.clone().validated(gamma).map_err(|e| e.to_string())?;
            let mut v = to(&s);
            if let Value::Object(m) = &mut v {
                m.shift_remove("algorithm");
            }
            v
        }
    })
}

/// Serialization behind a trait object (the settings structs differ in type).
mod erased {
    pub trait Ser {
        fn json(&self) -> serde_json::Value;
    }
    impl<T: serde::Serialize> Ser for T {
        fn json(&self) -> serde_json::Value {
            serde_json::to_value(self).expect("settings serialize")
        }
    }
}

/// The column of a run key: `run_<key>` when a problem key has the same name.
fn run_column(key: &str) -> String {
    if GENERATOR_KEYS.contains(&key) || key == "file" || key == "files" {
        format!("run_{key}")
    } else {
        key.to_string()
    }
}

impl Sweep {
    /// Read and expand the spec at `path`; every job is resolved and validated, so a bad
    /// key or value is reported before anything runs.
    pub fn load(path: &Path) -> UserResult<Self> {
        let source = read(path)?;
        let Value::Object(top) = &source else {
            return Err(bad(path, "a sweep spec is a table"));
        };
        for key in top.keys() {
            if !["name", "problem", "run", "plot"].contains(&key.as_str()) {
                return Err(bad(
                    path,
                    format!("unknown key `{key}` (known: name, problem, run, plot)"),
                ));
            }
        }
        let name = match top.get("name") {
            Some(Value::String(s)) => s.clone(),
            Some(other) => return Err(bad(path, format!("name = {other}: expected a string"))),
            None => path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into()),
        };
        let problem_table = match top.get("problem") {
            Some(Value::Object(t)) => t,
            _ => return Err(bad(path, "no [problem] table")),
        };
        let runs: Vec<&Map<String, Value>> = match top.get("run") {
            Some(Value::Array(a)) if !a.is_empty() => a
                .iter()
                .map(|r| r.as_object().ok_or_else(|| bad(path, "[[run]] is a table")))
                .collect::<UserResult<_>>()?,
            _ => return Err(bad(path, "no [[run]] table")),
        };
        let plot: PlotSpec = match top.get("plot") {
            Some(v) => {
                serde_json::from_value(v.clone()).map_err(|e| bad(path, format!("[plot]: {e}")))?
            }
            None => PlotSpec::default(),
        };
        let problems = problems(path, problem_table)?;

        let mut columns: Vec<String> = ["file"]
            .iter()
            .copied()
            .chain(GENERATOR_KEYS)
            .filter(|k| problems.iter().any(|p| p.keys.contains_key(*k)))
            .map(str::to_string)
            .collect();
        columns.push("algorithm".into());
        let mut run_keys: Vec<String> = runs
            .iter()
            .flat_map(|r| r.keys())
            .filter(|k| *k != "algorithm")
            .map(|k| run_column(k))
            .collect();
        run_keys.sort();
        run_keys.dedup();
        columns.extend(run_keys);

        let mut jobs = Vec::new();
        for (r, run) in runs.iter().enumerate() {
            let axes: Vec<(String, Vec<Value>)> =
                run.iter().map(|(k, v)| (k.clone(), axis(v))).collect();
            for given in product(&axes) {
                for p in &problems {
                    let spec = resolve_run(&given, p.gamma).map_err(|e| {
                        bad(
                            path,
                            format!("[[run]] {} ({}): {e}", r + 1, given_summary(&given)),
                        )
                    })?;
                    check_memory(&spec, p.n, p.k, p.gamma).map_err(|e| {
                        bad(
                            path,
                            format!("[[run]] {} ({}): {e}", r + 1, given_summary(&given)),
                        )
                    })?;
                    let id = job_id(&p.spec, &spec);
                    let mut keys = Map::new();
                    for c in &columns {
                        let v = p.keys.get(c).cloned().or_else(|| {
                            given
                                .iter()
                                .find(|(k, _)| run_column(k) == *c)
                                .map(|(_, v)| v.clone())
                        });
                        if let Some(v) = v {
                            keys.insert(c.clone(), v);
                        }
                    }
                    jobs.push(Job {
                        id,
                        keys,
                        problem: p.spec.clone(),
                        run: spec,
                        n: p.n,
                        k: p.k,
                    });
                }
            }
        }
        let mut seen = BTreeMap::new();
        for (i, j) in jobs.iter().enumerate() {
            if let Some(first) = seen.insert(j.id.clone(), i) {
                return Err(bad(
                    path,
                    format!(
                        "jobs {} and {} are the same run (id {}): remove the repeated value",
                        first + 1,
                        i + 1,
                        j.id
                    ),
                ));
            }
        }
        Ok(Self {
            name,
            source: source.clone(),
            columns,
            jobs,
            plot,
        })
    }
}

/// Refuse, before anything runs, a model-free job whose rollouts cannot fit in memory
/// (the library's estimate, as `lqc model-free` checks it).
fn check_memory(spec: &RunSpec, n: usize, k: usize, gamma: f64) -> UserResult<()> {
    if !spec.algorithm.starts_with("model-free") {
        return Ok(());
    }
    let tagged = tagged(&spec.algorithm, &spec.algorithm_settings);
    let Ok(settings) = serde_json::from_value::<Algorithm>(tagged) else {
        return Ok(());
    };
    let horizon = settings
        .horizon()
        .unwrap_or_else(|| lqc::model_free::default_horizon(gamma));
    lqc_io::memory::require(
        settings.memory_bytes(n, k, horizon),
        &format!(
            "{} with {} rollouts of {horizon} steps (n = {n}, k = {k})",
            spec.algorithm,
            settings.rollouts()
        ),
    )
}

fn given_summary(given: &Map<String, Value>) -> String {
    given
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}
