//! Reading a spec, its grid axes and their product, and job ids: the SHA-256 of the
//! canonical JSON of a resolved job.

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::{json, Map, Value};
use sha2::{Digest, Sha256};

use super::{ProblemSpec, RunSpec, FORMAT};
use lqc_io::error::{UserError, UserResult};

pub(super) fn bad(spec: &Path, what: impl std::fmt::Display) -> UserError {
    UserError::input(format!("{}: {what}", spec.display()))
}

/// Read a spec file (`.toml` or `.json`) into JSON, with every input's checks
/// ([`lqc_io::input::read_value`]: a regular file, duplicate keys and non-finite numbers
/// refused, one-line parse errors).
pub(super) fn read(path: &Path) -> UserResult<Value> {
    lqc_io::input::read_value(path)
}

/// A key's values: a list is an axis, anything else one value; an empty list is an error.
pub(super) fn axis(spec: &Path, key: &str, v: &Value) -> UserResult<Vec<Value>> {
    match v {
        Value::Array(a) if a.is_empty() => Err(bad(
            spec,
            format!("{key} = []: an empty list (a grid axis needs at least one value)"),
        )),
        Value::Array(a) => Ok(a.clone()),
        other => Ok(vec![other.clone()]),
    }
}

/// The number of combinations of axes of these lengths (saturating, so that a product
/// of user sizes never overflows).
pub(super) fn count(lengths: impl IntoIterator<Item = usize>) -> usize {
    lengths.into_iter().fold(1usize, |a, b| a.saturating_mul(b))
}

/// Every combination of the axes, in key order, each as key → value.
pub(super) fn product(axes: &[(String, Vec<Value>)]) -> Vec<Map<String, Value>> {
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
pub(super) fn canonical(v: &Value) -> Value {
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

pub(super) fn sha256_hex(bytes: &[u8]) -> String {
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
