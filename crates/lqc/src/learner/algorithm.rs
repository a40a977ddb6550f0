//! [`Algorithm`]: any learner's settings, as one value.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::{Map, Value};

use super::{registry, DynLearner, ExactUpdate, Kind, Learner, ModelFreeUpdate};
use crate::driver::RunSettings;
use crate::error::{AlgorithmError, SettingsError};
use crate::model_free::Objective;

/// The learner of a job with its settings: any [`Learner`], the library's (listed in
/// [`registry::LEARNERS`]) or a user's. Serialized flat with the learner's name as the tag
/// `algorithm` (`{"algorithm": "rpg", "step": "lemma", ...}`); deserialized through the
/// registry.
pub struct Algorithm(Box<dyn DynLearner>);

impl Algorithm {
    /// `settings`' learner with these settings.
    pub fn new<T: Learner>(settings: T) -> Self {
        Self(Box::new(settings))
    }

    /// The library's defaults of the learner named `name` (any name of
    /// [`registry::LEARNERS`]: `"rpg"`, `"model-free-ipo"`, ...).
    pub fn default_for(name: &str) -> Result<Self, SettingsError> {
        Ok(registry::find(name, None)?.defaults())
    }

    /// The learner named `name` ([`registry::find`]: `kind` given, its short names too,
    /// `"ipo"` for `"model-free-ipo"`) with the settings `given` over its defaults, checked
    /// as the settings' own deserializer checks them and every key known: THE rule by
    /// which `--set KEY=VALUE`, the sweep's `[[run]]` keys and Python's keyword settings
    /// override a default. `known_elsewhere` lists keys the caller takes itself (named in
    /// the error, never applied here).
    pub fn from_settings(
        name: &str,
        kind: Option<Kind>,
        given: &Map<String, Value>,
        known_elsewhere: &[&str],
    ) -> Result<Self, SettingsError> {
        registry::find(name, kind)?
            .defaults()
            .with_settings(given, known_elsewhere)
    }

    /// The learner's name (`"model-free-rpg"`, ...).
    pub fn tag(&self) -> &'static str {
        self.0.name()
    }

    /// Exact or model-free.
    pub fn kind(&self) -> Kind {
        self.0.kind()
    }

    /// Whether the learner learns from an environment (it never sees the model).
    pub fn is_model_free(&self) -> bool {
        self.kind() == Kind::ModelFree
    }

    /// The settings, if the learner is `T`'s.
    pub fn settings<T: Learner>(&self) -> Option<&T> {
        self.0.as_any().downcast_ref()
    }

    /// The settings to change in place, if the learner is `T`'s.
    pub fn settings_mut<T: Learner>(&mut self) -> Option<&mut T> {
        self.0.as_any_mut().downcast_mut()
    }

    /// The settings as a JSON object, without the tag.
    pub fn settings_map(&self) -> Map<String, Value> {
        self.0.to_map()
    }

    /// The default number of updates.
    pub fn default_iterations(&self) -> usize {
        self.0.default_iterations()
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
        Ok(Self(self.0.validated(gamma)?))
    }

    /// The settings of an annealed run's stages.
    pub(crate) fn annealed(self) -> Self {
        Self(self.0.annealed())
    }

    /// Rollouts of one model-free update (0 for exact learners).
    pub fn rollouts(&self) -> usize {
        self.0.rollouts()
    }

    /// The rollout length of a model-free learner (`None` for exact learners, and before
    /// validation: the default rule).
    pub fn horizon(&self) -> Option<usize> {
        self.0.horizon()
    }

    /// State-steps one model-free update simulates on average with rollouts of `horizon`
    /// steps; 0 for exact learners.
    pub fn state_steps_per_iteration(&self, horizon: usize) -> f64 {
        self.0.state_steps_per_iteration(horizon)
    }

    /// An upper estimate of the bytes one update holds at once on a system with `n`
    /// states and `k` actions; 0 for exact learners.
    pub fn memory_bytes(&self, n: usize, k: usize, horizon: usize) -> f64 {
        self.0.memory_bytes(n, k, horizon)
    }

    /// What a run of these settings will take on a system with `n` states and `k`
    /// actions, discount `gamma`, `iterations` updates: THE estimate every front end
    /// checks before it starts (memory) and shows (notes).
    pub fn preflight(&self, n: usize, k: usize, gamma: f64, iterations: usize) -> Preflight {
        let horizon = self
            .horizon()
            .unwrap_or_else(|| crate::model_free::default_horizon(gamma.clamp(1e-9, 1.0 - 1e-9)));
        let (nf, kf) = (n as f64, k as f64);
        // The learner's own estimate, and the policy's and its gradients' matrices.
        let bytes = self.memory_bytes(n, k, horizon) + 8.0 * (4.0 * nf * kf + 2.0 * kf * kf);
        let state_steps = self.state_steps_per_iteration(horizon) * iterations as f64;
        let mut notes: Vec<String> = self.0.cost_note(n, k, horizon).into_iter().collect();
        if state_steps > 1e10 {
            notes.push(format!(
                "note: this run simulates ~{state_steps:.1e} state-steps (n = {n}, k = {k}); at ~1e6-1e7 a second that is {:.1e} to {:.1e} hours. Ctrl-C stops it and writes the iterations done.",
                state_steps / 1e7 / 3600.0,
                state_steps / 1e6 / 3600.0
            ));
        }
        Preflight {
            horizon,
            rollouts: self.rollouts(),
            bytes,
            state_steps,
            notes,
        }
    }

    /// These settings with the keys of `given` replaced ([`Algorithm::from_settings`]'s
    /// rule, from these settings instead of the defaults).
    pub fn with_settings(
        &self,
        given: &Map<String, Value>,
        known_elsewhere: &[&str],
    ) -> Result<Self, SettingsError> {
        Ok(Self(self.0.with_settings(given, known_elsewhere)?))
    }

    /// The exact update of an exact learner.
    pub(crate) fn exact_update(&self) -> Option<Result<ExactUpdate, SettingsError>> {
        self.0.exact_update()
    }

    /// The model-free update for `objective`, and the settings in force (horizon
    /// resolved).
    pub(crate) fn model_free_learner(
        &self,
        objective: Objective,
    ) -> Result<(ModelFreeUpdate, Algorithm), AlgorithmError> {
        match self.0.model_free_update(objective) {
            Some(r) => r.map(|(u, resolved)| (u, Self(resolved))),
            None => Err(SettingsError::Malformed(format!(
                "algorithm {} needs the model, not an environment",
                self.tag()
            ))
            .into()),
        }
    }
}

impl Clone for Algorithm {
    fn clone(&self) -> Self {
        Self(self.0.clone_box())
    }
}

impl std::fmt::Debug for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Algorithm({}: {:?})", self.tag(), self.0)
    }
}

impl PartialEq for Algorithm {
    fn eq(&self, other: &Self) -> bool {
        self.0.same(other.0.as_ref())
    }
}

impl Serialize for Algorithm {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = Map::new();
        m.insert("algorithm".into(), Value::String(self.tag().into()));
        m.extend(self.0.to_map());
        m.serialize(s)
    }
}

impl<'de> Deserialize<'de> for Algorithm {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let mut m = Map::<String, Value>::deserialize(d)?;
        let name = match m.remove("algorithm") {
            Some(Value::String(s)) => s,
            Some(other) => {
                return Err(D::Error::custom(format!(
                    "algorithm = {other}: expected a learner's name"
                )))
            }
            None => return Err(D::Error::missing_field("algorithm")),
        };
        let entry = registry::find(&name, None).map_err(D::Error::custom)?;
        entry
            .parse(Value::Object(m))
            .map_err(|e| D::Error::custom(e.to_string()))
    }
}

/// What a run will take, before it starts ([`Algorithm::preflight`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Preflight {
    /// The rollout length in force (model-free learners).
    pub horizon: usize,
    /// Rollouts an update.
    pub rollouts: usize,
    /// An upper estimate of the bytes an update holds at once.
    pub bytes: f64,
    /// State-steps the whole run simulates.
    pub state_steps: f64,
    /// Notes for the user (a large LSTD-Q system, a very long run).
    pub notes: Vec<String>,
}
