//! What an update reports about its step beyond the policy: a learner's own key–value
//! record ([`Kv`], after argmin's `KV`), written into each iteration of the run file, and
//! why it kept the current policy ([`Kept`]), when it did.

use crate::error::AlgorithmError;

/// A learner's own per-iteration values, in the order it gave them: the driver records
/// them with the iterate (`Record::diagnostics`) and the run file writes each as a key of
/// the iteration. A new learner reports here instead of adding a field to the driver.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Kv(Vec<(&'static str, KvValue)>);

/// One value of a [`Kv`].
#[derive(Clone, Debug, PartialEq)]
pub enum KvValue {
    /// A real number (a non-finite one is written as `null`).
    Float(f64),
    /// A count.
    Int(u64),
    /// A flag.
    Bool(bool),
    /// A short text.
    Text(String),
}

impl From<f64> for KvValue {
    fn from(v: f64) -> Self {
        KvValue::Float(v)
    }
}
impl From<u64> for KvValue {
    fn from(v: u64) -> Self {
        KvValue::Int(v)
    }
}
impl From<usize> for KvValue {
    fn from(v: usize) -> Self {
        KvValue::Int(v as u64)
    }
}
impl From<bool> for KvValue {
    fn from(v: bool) -> Self {
        KvValue::Bool(v)
    }
}
impl From<String> for KvValue {
    fn from(v: String) -> Self {
        KvValue::Text(v)
    }
}

impl Kv {
    /// An empty record.
    pub fn new() -> Self {
        Self::default()
    }

    /// The record with `key = value` added (a key given twice keeps its last value).
    pub fn with(mut self, key: &'static str, value: impl Into<KvValue>) -> Self {
        self.push(key, value);
        self
    }

    /// Add `key = value` (a key given twice keeps its last value).
    pub fn push(&mut self, key: &'static str, value: impl Into<KvValue>) {
        let value = value.into();
        match self.0.iter_mut().find(|(k, _)| *k == key) {
            Some(slot) => slot.1 = value,
            None => self.0.push((key, value)),
        }
    }

    /// The value of `key`.
    pub fn get(&self, key: &str) -> Option<&KvValue> {
        self.0.iter().find(|(k, _)| *k == key).map(|(_, v)| v)
    }

    /// The pairs in order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, &KvValue)> {
        self.0.iter().map(|(k, v)| (*k, v))
    }

    /// No pairs.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

/// Why an update kept the current policy instead of moving it: its estimate was not
/// usable yet (the next update has more data). Written to the run file as `kept` (the
/// snake_case name) with the full message in `note`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kept {
    /// Too few transitions for the estimate's features (a critic's warm-up, a fit's first
    /// data).
    NotEnoughData,
    /// The estimate's linear system was singular (too few or too little varied data).
    SingularEstimate,
    /// The estimate of `H_K = R + gamma B^T P_K B` was not positive definite.
    NotPositiveDefinite,
    /// The estimated model was not a valid problem.
    InvalidEstimate,
    /// The estimated problem had no stabilizing optimum.
    NoOptimum,
}

impl Kept {
    /// The snake_case name of the run file's `kept`.
    pub fn name(self) -> &'static str {
        match self {
            Kept::NotEnoughData => "not_enough_data",
            Kept::SingularEstimate => "singular_estimate",
            Kept::NotPositiveDefinite => "not_positive_definite",
            Kept::InvalidEstimate => "invalid_estimate",
            Kept::NoOptimum => "no_optimum",
        }
    }

    /// The cause of an estimate's failure.
    pub fn of(e: &AlgorithmError) -> Self {
        match e {
            AlgorithmError::NotEnoughData { .. } => Kept::NotEnoughData,
            AlgorithmError::NotPositiveDefinite { .. } => Kept::NotPositiveDefinite,
            _ => Kept::SingularEstimate,
        }
    }
}

/// A kept policy: the cause and the message the run file's `note` carries.
#[derive(Clone, Debug, PartialEq)]
pub struct KeptPolicy {
    /// The cause.
    pub cause: Kept,
    /// `"kept the policy: ..."`, what the estimate said.
    pub message: String,
}

impl KeptPolicy {
    /// The policy kept for `cause`, with the message `kept the policy: {why}`.
    pub fn because(cause: Kept, why: impl std::fmt::Display) -> Self {
        Self {
            cause,
            message: format!("kept the policy: {why}"),
        }
    }
}
