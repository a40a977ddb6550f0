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

/// Read a spec file (`.toml` or `.json`) into JSON.
pub(super) fn read(path: &Path) -> UserResult<Value> {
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
pub(super) fn axis(v: &Value) -> Vec<Value> {
    match v {
        Value::Array(a) => a.clone(),
        other => vec![other.clone()],
    }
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
