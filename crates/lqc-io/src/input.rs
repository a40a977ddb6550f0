//! Reading problem and policy files (`.json` or `.toml`, by extension).
//!
//! Matrices are lists of rows, or a string: the path of a `.npy` file relative to
//! the file that names it. Every error names the file, the field and what is wrong.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use faer::Mat;
use lqc::{GaussianPolicy, Problem};

use crate::error::{UserError, UserResult};
use crate::npy::{io_reason, read_matrix};

/// A parsed file as a tree; keeps NaN/inf from TOML (JSON has no such literals).
#[derive(Debug, Clone)]
pub enum Node {
    /// A number.
    Num(f64),
    /// A string.
    Str(String),
    /// A list of numbers (8 bytes a number: a huge matrix row stays compact).
    Row(Vec<f64>),
    /// A list.
    List(Vec<Node>),
    /// A table / object.
    Table(BTreeMap<String, Node>),
    /// Anything else (bool, null, date), with its kind.
    Other(&'static str),
}

impl Node {
    fn kind(&self) -> &'static str {
        match self {
            Node::Num(_) => "a number",
            Node::Str(_) => "a string",
            Node::Row(_) | Node::List(_) => "a list",
            Node::Table(_) => "a table",
            Node::Other(k) => k,
        }
    }
}

/// JSON parsed straight into a [`Node`] (no `serde_json::Value` in between): numbers read
/// exactly (serde_json's `float_roundtrip`), lists of numbers as compact [`Node::Row`]s,
/// and a key that appears twice in one object is an error (as in TOML), not "the last
/// wins".
impl<'de> serde::Deserialize<'de> for Node {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Node;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a JSON value")
            }
            fn visit_f64<E>(self, v: f64) -> Result<Node, E> {
                Ok(Node::Num(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<Node, E> {
                Ok(Node::Num(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<Node, E> {
                Ok(Node::Num(v as f64))
            }
            fn visit_str<E>(self, v: &str) -> Result<Node, E> {
                Ok(Node::Str(v.to_string()))
            }
            fn visit_string<E>(self, v: String) -> Result<Node, E> {
                Ok(Node::Str(v))
            }
            fn visit_bool<E>(self, _: bool) -> Result<Node, E> {
                Ok(Node::Other("a boolean"))
            }
            fn visit_unit<E>(self) -> Result<Node, E> {
                Ok(Node::Other("null"))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Node, A::Error> {
                let mut row = Vec::new();
                while let Some(item) = seq.next_element::<Node>()? {
                    match item {
                        Node::Num(v) => row.push(v),
                        other => {
                            // Not a list of numbers: the general list.
                            let mut list: Vec<Node> = row.into_iter().map(Node::Num).collect();
                            list.push(other);
                            while let Some(item) = seq.next_element::<Node>()? {
                                list.push(item);
                            }
                            return Ok(Node::List(list));
                        }
                    }
                }
                Ok(Node::Row(row))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Node, A::Error> {
                let mut table = BTreeMap::new();
                while let Some(key) = map.next_key::<String>()? {
                    let value = map.next_value::<Node>()?;
                    if table.contains_key(&key) {
                        return Err(serde::de::Error::custom(format!("duplicate key '{key}'")));
                    }
                    table.insert(key, value);
                }
                Ok(Node::Table(table))
            }
        }
        d.deserialize_any(V)
    }
}

fn from_toml(v: toml::Value) -> Node {
    use toml::Value;
    match v {
        Value::Float(f) => Node::Num(f),
        Value::Integer(i) => Node::Num(i as f64),
        Value::String(s) => Node::Str(s),
        Value::Array(a) => {
            let items: Vec<Node> = a.into_iter().map(from_toml).collect();
            if items.iter().all(|n| matches!(n, Node::Num(_))) {
                Node::Row(
                    items
                        .into_iter()
                        .map(|n| match n {
                            Node::Num(v) => v,
                            _ => unreachable!("checked above"),
                        })
                        .collect(),
                )
            } else {
                Node::List(items)
            }
        }
        Value::Table(t) => Node::Table(t.into_iter().map(|(k, v)| (k, from_toml(v))).collect()),
        Value::Boolean(_) => Node::Other("a boolean"),
        Value::Datetime(_) => Node::Other("a date"),
    }
}

/// The one-line error of a TOML parse: where (line, column) and what, shortened.
fn toml_error(label: &str, text: &str, e: &toml::de::Error) -> UserError {
    let (line, col) = e
        .span()
        .map(|s| {
            let before = &text[..s.start.min(text.len())];
            (
                before.matches('\n').count() + 1,
                before.len() - before.rfind('\n').map_or(0, |p| p + 1) + 1,
            )
        })
        .unwrap_or((0, 0));
    UserError::input(format!(
        "{label}: malformed TOML at line {line} column {col}: {}",
        shorten(&e.message().trim().replace('\n', "; "), 200)
    ))
}

/// `s` cut to at most `max` characters, with "..." when cut.
pub fn shorten(s: &str, max: usize) -> String {
    if s.chars().count() <= max {
        s.to_string()
    } else {
        let cut: String = s.chars().take(max).collect();
        format!("{cut}...")
    }
}

/// A JSON value whose objects refuse duplicate keys (the last would silently win).
struct Strict(serde_json::Value);

impl<'de> serde::Deserialize<'de> for Strict {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde_json::Value;
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Strict;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a JSON value")
            }
            fn visit_bool<E>(self, v: bool) -> Result<Strict, E> {
                Ok(Strict(Value::Bool(v)))
            }
            fn visit_i64<E>(self, v: i64) -> Result<Strict, E> {
                Ok(Strict(v.into()))
            }
            fn visit_u64<E>(self, v: u64) -> Result<Strict, E> {
                Ok(Strict(v.into()))
            }
            fn visit_f64<E>(self, v: f64) -> Result<Strict, E> {
                Ok(Strict(
                    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number),
                ))
            }
            fn visit_str<E>(self, v: &str) -> Result<Strict, E> {
                Ok(Strict(Value::String(v.to_string())))
            }
            fn visit_string<E>(self, v: String) -> Result<Strict, E> {
                Ok(Strict(Value::String(v)))
            }
            fn visit_unit<E>(self) -> Result<Strict, E> {
                Ok(Strict(Value::Null))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Strict, A::Error> {
                let mut v = Vec::new();
                while let Some(Strict(item)) = seq.next_element::<Strict>()? {
                    v.push(item);
                }
                Ok(Strict(Value::Array(v)))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<Strict, A::Error> {
                let mut m = serde_json::Map::new();
                while let Some(key) = map.next_key::<String>()? {
                    let Strict(value) = map.next_value::<Strict>()?;
                    if m.contains_key(&key) {
                        return Err(serde::de::Error::custom(format!("duplicate key '{key}'")));
                    }
                    m.insert(key, value);
                }
                Ok(Strict(Value::Object(m)))
            }
        }
        d.deserialize_any(V)
    }
}

/// A TOML value as JSON; a non-finite float (`nan`, `inf`) is refused, naming its key
/// (JSON has none: it would silently become `null`, "not set").
fn toml_to_json(v: toml::Value, at: &str) -> Result<serde_json::Value, String> {
    use serde_json::Value;
    Ok(match v {
        toml::Value::Float(f) => match serde_json::Number::from_f64(f) {
            Some(n) => Value::Number(n),
            None => return Err(format!("{at} = {f}: not a finite number")),
        },
        toml::Value::Integer(i) => i.into(),
        toml::Value::String(s) => Value::String(s),
        toml::Value::Boolean(b) => Value::Bool(b),
        toml::Value::Datetime(d) => Value::String(d.to_string()),
        toml::Value::Array(a) => Value::Array(
            a.into_iter()
                .map(|x| toml_to_json(x, at))
                .collect::<Result<_, _>>()?,
        ),
        toml::Value::Table(t) => {
            let mut m = serde_json::Map::new();
            for (k, x) in t {
                let here = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                m.insert(k, toml_to_json(x, &here)?);
            }
            Value::Object(m)
        }
    })
}

/// Read a `.json` or `.toml` file (a sweep spec) as a JSON value, with the checks of
/// every input: a regular file, its size against memory, UTF-8, a one-line parse error
/// (line and column, shortened), duplicate keys refused in JSON as in TOML, and no
/// non-finite number (TOML's `nan`, `inf`).
pub fn read_value(path: &Path) -> UserResult<serde_json::Value> {
    let label = path.display().to_string();
    let size = crate::npy::regular_file(path, &label)?;
    crate::memory::require(8.0 * size as f64, &format!("reading {label}"))?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let bytes = std::fs::read(path)
        .map_err(|e| UserError::input(format!("{label}: cannot read: {}", io_reason(&e))))?;
    let text = String::from_utf8(bytes)
        .map_err(|_| UserError::input(format!("{label}: is not UTF-8 text")))?;
    match ext.as_deref() {
        Some("json") => {
            let mut de = serde_json::Deserializer::from_str(&text);
            let v = <Strict as serde::Deserialize>::deserialize(&mut de)
                .and_then(|v| de.end().map(|_| v))
                .map_err(|e| {
                    let what = if e.is_eof() {
                        "truncated JSON"
                    } else {
                        "malformed JSON"
                    };
                    UserError::input(format!("{label}: {what}: {}", shorten(&e.to_string(), 200)))
                })?;
            Ok(v.0)
        }
        Some("toml") => {
            let t: toml::Table =
                toml::from_str(&text).map_err(|e| toml_error(&label, &text, &e))?;
            toml_to_json(toml::Value::Table(t), "")
                .map_err(|e| UserError::input(format!("{label}: {e}")))
        }
        _ => Err(UserError::input(format!(
            "{label}: unknown file type, expected a .json or .toml extension"
        ))),
    }
}

/// Read and parse a `.json` or `.toml` file into a top-level table.
pub fn read_table(path: &Path) -> UserResult<BTreeMap<String, Node>> {
    let label = path.display().to_string();
    let size = crate::npy::regular_file(path, &label)?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    if !matches!(ext.as_deref(), Some("json") | Some("toml")) {
        return Err(UserError::input(format!(
            "{label}: unknown file type, expected a .json or .toml extension"
        )));
    }
    // The text, then its parse: numbers kept as 8-byte f64 (a number takes at least 2
    // bytes of text), structure and rows besides: at most ~6 bytes a byte of text.
    crate::memory::require(6.0 * size as f64, &format!("reading {label}"))?;
    let bytes = std::fs::read(path)
        .map_err(|e| UserError::input(format!("{label}: cannot read: {}", io_reason(&e))))?;
    let text = String::from_utf8(bytes)
        .map_err(|_| UserError::input(format!("{label}: is not UTF-8 text")))?;
    let root = match ext.as_deref() {
        Some("json") => {
            let mut de = serde_json::Deserializer::from_str(&text);
            let v = <Node as serde::Deserialize>::deserialize(&mut de)
                .and_then(|v| de.end().map(|_| v))
                .map_err(|e| {
                    let what = if e.is_eof() {
                        "truncated JSON"
                    } else {
                        "malformed JSON"
                    };
                    UserError::input(format!("{label}: {what}: {e}"))
                })?;
            v
        }
        Some("toml") => {
            let t: toml::Table =
                toml::from_str(&text).map_err(|e| toml_error(&label, &text, &e))?;
            from_toml(toml::Value::Table(t))
        }
        _ => {
            return Err(UserError::input(format!(
                "{label}: unknown file type, expected a .json or .toml extension"
            )))
        }
    };
    match root {
        Node::Table(t) => Ok(t),
        other => Err(UserError::input(format!(
            "{label}: the top level is {}, expected an object/table",
            other.kind()
        ))),
    }
}

/// Parse a matrix field: a list of rows, a single number (1×1) or a `.npy` path relative to `base`.
pub fn parse_matrix(node: &Node, name: &str, base: &Path, label: &str) -> UserResult<Mat<f64>> {
    match node {
        Node::Str(rel) => {
            let p = base.join(rel);
            read_matrix(&p, &format!("{label}: {name}"))
        }
        Node::Num(v) => Ok(Mat::from_fn(1, 1, |_, _| *v)),
        Node::Row(r) if r.is_empty() => Err(UserError::input(format!(
            "{label}: {name} is an empty list, expected a list of rows"
        ))),
        Node::Row(_) => Err(UserError::input(format!(
            "{label}: {name} is a list of numbers, expected a list of rows (e.g. [[1.0, 0.0], [0.0, 1.0]]; a 1x1 matrix may be a bare number)"
        ))),
        Node::List(rows) => {
            if rows.is_empty() {
                return Err(UserError::input(format!(
                    "{label}: {name} is an empty list, expected a list of rows"
                )));
            }
            let mut data: Vec<&[f64]> = Vec::with_capacity(rows.len());
            for (i, row) in rows.iter().enumerate() {
                let r = match row {
                    Node::Row(r) => r.as_slice(),
                    Node::List(entries) => {
                        let (j, bad) = entries
                            .iter()
                            .enumerate()
                            .find(|(_, e)| !matches!(e, Node::Num(_)))
                            .expect("a list of numbers is a Row");
                        return Err(UserError::input(format!(
                            "{label}: {name}[{i}][{j}] is {}, expected a number",
                            bad.kind()
                        )));
                    }
                    _ => {
                        return Err(UserError::input(format!(
                            "{label}: {name} must be a list of rows (e.g. [[1.0, 0.0], [0.0, 1.0]]), but row {i} is {}",
                            row.kind()
                        )))
                    }
                };
                if let Some(first) = data.first() {
                    if r.len() != first.len() {
                        return Err(UserError::input(format!(
                            "{label}: {name} is ragged: row {i} has {} entries, row 0 has {}",
                            r.len(),
                            first.len()
                        )));
                    }
                }
                data.push(r);
            }
            let cols = data[0].len();
            if cols == 0 {
                return Err(UserError::input(format!("{label}: {name} has empty rows")));
            }
            Ok(Mat::from_fn(data.len(), cols, |i, j| data[i][j]))
        }
        other => Err(UserError::input(format!(
            "{label}: {name} is {}, expected a list of rows or the path of a .npy file",
            other.kind()
        ))),
    }
}

fn base_dir(path: &Path) -> PathBuf {
    path.parent().map(Path::to_path_buf).unwrap_or_default()
}

fn check_keys(table: &BTreeMap<String, Node>, allowed: &[&str], label: &str) -> UserResult<()> {
    for key in table.keys() {
        if !allowed.contains(&key.as_str()) {
            return Err(UserError::input(format!(
                "{label}: unknown field '{key}' (allowed: {})",
                allowed.join(", ")
            )));
        }
    }
    Ok(())
}

fn required<'a>(table: &'a BTreeMap<String, Node>, key: &str, label: &str) -> UserResult<&'a Node> {
    table
        .get(key)
        .ok_or_else(|| UserError::input(format!("{label}: missing field '{key}'")))
}

fn number(node: &Node, key: &str, label: &str) -> UserResult<f64> {
    match node {
        Node::Num(v) => Ok(*v),
        other => Err(UserError::input(format!(
            "{label}: {key} is {}, expected a number",
            other.kind()
        ))),
    }
}

/// The entropy weight as written in a problem file.
enum Tau {
    Value(f64),
    SigmaMinR,
}

/// The `.npy` files a problem file names (its matrix fields given as paths), resolved
/// against the file's folder.
pub fn problem_matrix_files(path: &Path) -> UserResult<Vec<PathBuf>> {
    let table = read_table(path)?;
    let base = base_dir(path);
    Ok(["A", "B", "Q", "R", "W", "D0"]
        .iter()
        .filter_map(|k| match table.get(*k) {
            Some(Node::Str(rel)) => Some(base.join(rel)),
            _ => None,
        })
        .collect())
}

/// Load and validate a problem file (format in the README): `gamma`, `tau`, `A`, `B`,
/// `Q`, `R` (and `W`, `D0`), each matrix a list of rows, a number or a `.npy` path.
#[allow(non_snake_case)]
pub fn load_problem(path: &Path) -> UserResult<Problem> {
    let label = path.display().to_string();
    let table = read_table(path)?;
    check_keys(
        &table,
        &["gamma", "tau", "A", "B", "Q", "R", "W", "D0", "meta"],
        &label,
    )?;
    let base = base_dir(path);
    let gamma = number(required(&table, "gamma", &label)?, "gamma", &label)?;
    let tau = match required(&table, "tau", &label)? {
        Node::Num(v) => Tau::Value(*v),
        Node::Str(s) if s == "sigma_min_R" => Tau::SigmaMinR,
        other => {
            return Err(UserError::input(format!(
                "{label}: tau is {}, expected a positive number or the string \"sigma_min_R\"",
                other.kind()
            )))
        }
    };
    // Matrices in .npy files are read in parallel (reading and decoding is most of the
    // loading; inline ones are parsed already, and a small problem starts no threads);
    // errors are reported in the order of the sequential reading.
    let nodes = ["A", "B", "Q", "R", "W", "D0"].map(|key| (key, table.get(key)));
    let files = nodes
        .iter()
        .filter(|(_, node)| matches!(node, Some(Node::Str(_))))
        .count();
    let [A, B, Q, R, W, D0] = {
        use rayon::prelude::*;
        let read = |&(key, node): &(&str, Option<&Node>)| {
            node.map(|node| parse_matrix(node, key, &base, &label))
        };
        let read: Vec<Option<UserResult<Mat<f64>>>> = if files > 1 {
            nodes.par_iter().map(read).collect()
        } else {
            nodes.iter().map(read).collect()
        };
        <[Option<UserResult<Mat<f64>>>; 6]>::try_from(read).expect("six matrices")
    };
    let m = |key: &str, read: Option<UserResult<Mat<f64>>>| -> UserResult<Mat<f64>> {
        required(&table, key, &label)?;
        read.expect("a matrix read for a present key")
    };
    let (A, B, Q, R) = (m("A", A)?, m("B", B)?, m("Q", Q)?, m("R", R)?);
    let bad = |e: lqc::ProblemError| UserError::input(format!("{label}: {e}"));
    // tau = sigma_min(R) needs a validated R first: build with tau = 1, then rebuild.
    let tau_value = match tau {
        Tau::Value(v) => v,
        Tau::SigmaMinR => Problem::new(A.clone(), B.clone(), Q.clone(), R.clone(), gamma, 1.0)
            .map_err(bad)?
            .sigma_min_R(),
    };
    let mut problem = Problem::new(A, B, Q, R, gamma, tau_value).map_err(bad)?;
    if let Some(W) = W {
        problem = problem.with_W(W?).map_err(bad)?;
    }
    if let Some(D0) = D0 {
        problem = problem.with_D0(D0?).map_err(bad)?;
    }
    Ok(problem)
}

/// Load a policy file `{"K": ..., "Sigma": ...}` and check it against the problem.
#[allow(non_snake_case)]
pub fn load_policy(path: &Path, problem: &Problem) -> UserResult<GaussianPolicy> {
    read_policy(path)?.for_problem(problem)
}

/// A policy file's `K` and `Sigma`, read but not yet checked against a problem (so that
/// it can be read while the problem loads).
#[allow(non_snake_case)]
pub struct PolicyFile {
    label: String,
    K: Mat<f64>,
    Sigma: Mat<f64>,
}

impl PolicyFile {
    /// The policy, checked against `problem` (shapes, `Sigma` positive definite).
    pub fn for_problem(self, problem: &Problem) -> UserResult<GaussianPolicy> {
        let label = self.label;
        let bad = |e: lqc::ProblemError| UserError::input(format!("{label}: {e}"));
        GaussianPolicy::new_for(problem, self.K, self.Sigma).map_err(bad)
    }
}

/// Read a policy file (the first half of [`load_policy`]).
#[allow(non_snake_case)]
pub fn read_policy(path: &Path) -> UserResult<PolicyFile> {
    let label = path.display().to_string();
    let mut table = read_table(path)?;
    // A `solve` output is a policy file (its result fields are ignored), and so is a run
    // file of `train`, `transfer` or `model-free` (its final `policy`); any other key is
    // still refused.
    const SOLVE_RESULTS: [&str; 8] = [
        "q",
        "cost",
        "riccati_residual",
        "sda_steps",
        "newton_steps",
        "sda_precision",
        "P",
        "spectral_radius",
    ];
    const RUN_RESULTS: [&str; 7] = [
        "algorithm",
        "settings",
        "iterations",
        "policy",
        "optimal_cost",
        "stop",
        "transfer",
    ];
    let mut allowed = vec!["K", "Sigma", "meta"];
    allowed.extend(SOLVE_RESULTS);
    allowed.extend(RUN_RESULTS);
    check_keys(&table, &allowed, &label)?;
    if !table.contains_key("K") {
        if let Some(Node::Table(policy)) = table.remove("policy") {
            table = policy;
            check_keys(&table, &["K", "Sigma"], &format!("{label}: policy"))?;
        }
    }
    let base = base_dir(path);
    let K = parse_matrix(required(&table, "K", &label)?, "K", &base, &label)?;
    let Sigma = parse_matrix(required(&table, "Sigma", &label)?, "Sigma", &base, &label)?;
    Ok(PolicyFile { label, K, Sigma })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The matrices are read in parallel, and the error is the one of the sequential
    /// reading: of the first matrix in the order A, B, Q, R, W, D0, a missing field before
    /// an unreadable file; and the problem read is the one the files hold.
    #[test]
    #[allow(non_snake_case)]
    fn matrices_read_in_parallel_report_the_first_error_in_order() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let eye = Mat::<f64>::identity(2, 2);
        for (name, mat) in [
            ("A", &(Mat::<f64>::identity(2, 2) * faer::Scale(0.5))),
            ("B", &eye),
            ("Q", &eye),
            ("R", &eye),
            ("W", &eye),
        ] {
            crate::npy::write_matrix(&dir.path().join(format!("{name}.npy")), mat).unwrap();
        }
        let fields = |skip: &str, missing_file: &str| {
            let mut parts = vec!["\"gamma\": 0.9".to_string(), "\"tau\": 1.0".to_string()];
            for key in ["A", "B", "Q", "R", "W"] {
                if key != skip {
                    let file = if key == missing_file {
                        "absent.npy".to_string()
                    } else {
                        format!("{key}.npy")
                    };
                    parts.push(format!("\"{key}\": \"{file}\""));
                }
            }
            format!("{{{}}}", parts.join(", "))
        };
        let err = |text: String| {
            load_problem(&write("p.json", &text))
                .err()
                .unwrap()
                .to_string()
        };
        let e = err(fields("A", "B"));
        assert!(e.contains("missing field 'A'"), "{e}");
        let e = err(fields("", "Q"));
        assert!(e.contains(": Q: ") && !e.contains(": W: "), "{e}");
        let e = err(fields("", "W"));
        assert!(e.contains(": W: "), "{e}");
        let p = load_problem(&write("p.json", &fields("", ""))).unwrap();
        assert_eq!(p.A()[(1, 1)], 0.5);
        assert_eq!(p.W(), eye.as_ref());
    }
}
