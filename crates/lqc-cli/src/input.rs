//! Reading problem and policy files (`.json` or `.toml`, by extension).
//!
//! Matrices are lists of rows, or a string: the path of a `.npy` file relative to
//! the file that names it. Every error names the file, the field and what is wrong.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use faer::Mat;
use lqc::{GaussianPolicy, Lqc};

use crate::error::{CliError, CliResult};
use crate::npy::{io_reason, read_matrix};

/// A parsed file as a tree; keeps NaN/inf from TOML (JSON has no such literals).
#[derive(Debug, Clone)]
pub enum Node {
    /// A number.
    Num(f64),
    /// A string.
    Str(String),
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
            Node::List(_) => "a list",
            Node::Table(_) => "a table",
            Node::Other(k) => k,
        }
    }
}

fn from_json(v: serde_json::Value) -> Node {
    use serde_json::Value;
    match v {
        Value::Number(n) => Node::Num(n.as_f64().unwrap_or(f64::NAN)),
        Value::String(s) => Node::Str(s),
        Value::Array(a) => Node::List(a.into_iter().map(from_json).collect()),
        Value::Object(o) => Node::Table(o.into_iter().map(|(k, v)| (k, from_json(v))).collect()),
        Value::Bool(_) => Node::Other("a boolean"),
        Value::Null => Node::Other("null"),
    }
}

fn from_toml(v: toml::Value) -> Node {
    use toml::Value;
    match v {
        Value::Float(f) => Node::Num(f),
        Value::Integer(i) => Node::Num(i as f64),
        Value::String(s) => Node::Str(s),
        Value::Array(a) => Node::List(a.into_iter().map(from_toml).collect()),
        Value::Table(t) => Node::Table(t.into_iter().map(|(k, v)| (k, from_toml(v))).collect()),
        Value::Boolean(_) => Node::Other("a boolean"),
        Value::Datetime(_) => Node::Other("a date"),
    }
}

/// Read and parse a `.json` or `.toml` file into a top-level table.
pub fn read_table(path: &Path) -> CliResult<BTreeMap<String, Node>> {
    let label = path.display().to_string();
    if path.is_dir() {
        return Err(CliError::input(format!("{label}: is a folder, not a file")));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    if !matches!(ext.as_deref(), Some("json") | Some("toml")) {
        return Err(CliError::input(format!(
            "{label}: unknown file type, expected a .json or .toml extension"
        )));
    }
    let bytes = std::fs::read(path)
        .map_err(|e| CliError::input(format!("{label}: cannot read: {}", io_reason(&e))))?;
    let text = String::from_utf8(bytes)
        .map_err(|_| CliError::input(format!("{label}: is not UTF-8 text")))?;
    let root = match ext.as_deref() {
        Some("json") => {
            let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
                let what = if e.is_eof() {
                    "truncated JSON"
                } else {
                    "malformed JSON"
                };
                CliError::input(format!("{label}: {what}: {e}"))
            })?;
            from_json(v)
        }
        Some("toml") => {
            let t: toml::Table = toml::from_str(&text).map_err(|e| {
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
                CliError::input(format!(
                    "{label}: malformed TOML at line {line} column {col}: {}",
                    e.message().trim().replace('\n', "; ")
                ))
            })?;
            from_toml(toml::Value::Table(t))
        }
        _ => {
            return Err(CliError::input(format!(
                "{label}: unknown file type, expected a .json or .toml extension"
            )))
        }
    };
    match root {
        Node::Table(t) => Ok(t),
        other => Err(CliError::input(format!(
            "{label}: the top level is {}, expected an object/table",
            other.kind()
        ))),
    }
}

/// Parse a matrix field: a list of rows, a single number (1×1) or a `.npy` path relative to `base`.
pub fn parse_matrix(node: &Node, name: &str, base: &Path, label: &str) -> CliResult<Mat<f64>> {
    match node {
        Node::Str(rel) => {
            let p = base.join(rel);
            read_matrix(&p, &format!("{label}: {name}"))
        }
        Node::Num(v) => Ok(Mat::from_fn(1, 1, |_, _| *v)),
        Node::List(rows) => {
            if rows.is_empty() {
                return Err(CliError::input(format!(
                    "{label}: {name} is an empty list, expected a list of rows"
                )));
            }
            let mut data: Vec<Vec<f64>> = Vec::with_capacity(rows.len());
            for (i, row) in rows.iter().enumerate() {
                let Node::List(entries) = row else {
                    return Err(CliError::input(format!(
                        "{label}: {name} must be a list of rows (e.g. [[1.0, 0.0], [0.0, 1.0]]), but row {i} is {}",
                        row.kind()
                    )));
                };
                let mut r = Vec::with_capacity(entries.len());
                for (j, e) in entries.iter().enumerate() {
                    match e {
                        Node::Num(v) => r.push(*v),
                        other => {
                            return Err(CliError::input(format!(
                                "{label}: {name}[{i}][{j}] is {}, expected a number",
                                other.kind()
                            )))
                        }
                    }
                }
                if let Some(first) = data.first() {
                    if r.len() != first.len() {
                        return Err(CliError::input(format!(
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
                return Err(CliError::input(format!("{label}: {name} has empty rows")));
            }
            Ok(Mat::from_fn(data.len(), cols, |i, j| data[i][j]))
        }
        other => Err(CliError::input(format!(
            "{label}: {name} is {}, expected a list of rows or the path of a .npy file",
            other.kind()
        ))),
    }
}

fn base_dir(path: &Path) -> PathBuf {
    path.parent().map(Path::to_path_buf).unwrap_or_default()
}

fn check_keys(table: &BTreeMap<String, Node>, allowed: &[&str], label: &str) -> CliResult<()> {
    for key in table.keys() {
        if !allowed.contains(&key.as_str()) {
            return Err(CliError::input(format!(
                "{label}: unknown field '{key}' (allowed: {})",
                allowed.join(", ")
            )));
        }
    }
    Ok(())
}

fn required<'a>(table: &'a BTreeMap<String, Node>, key: &str, label: &str) -> CliResult<&'a Node> {
    table
        .get(key)
        .ok_or_else(|| CliError::input(format!("{label}: missing field '{key}'")))
}

fn number(node: &Node, key: &str, label: &str) -> CliResult<f64> {
    match node {
        Node::Num(v) => Ok(*v),
        other => Err(CliError::input(format!(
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

/// Load and validate a problem file (format in the README).
#[allow(non_snake_case)]
pub fn load_problem(path: &Path) -> CliResult<Lqc> {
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
            return Err(CliError::input(format!(
                "{label}: tau is {}, expected a positive number or the string \"sigma_min_R\"",
                other.kind()
            )))
        }
    };
    let m = |key: &str| -> CliResult<Mat<f64>> {
        parse_matrix(required(&table, key, &label)?, key, &base, &label)
    };
    let (A, B, Q, R) = (m("A")?, m("B")?, m("Q")?, m("R")?);
    let bad = |e: lqc::ProblemError| CliError::input(format!("{label}: {e}"));
    // tau = sigma_min(R) needs a validated R first: build with tau = 1, then rebuild.
    let tau_value = match tau {
        Tau::Value(v) => v,
        Tau::SigmaMinR => Lqc::new(A.clone(), B.clone(), Q.clone(), R.clone(), gamma, 1.0)
            .map_err(bad)?
            .sigma_min_R(),
    };
    let mut problem = Lqc::new(A, B, Q, R, gamma, tau_value).map_err(bad)?;
    if let Some(node) = table.get("W") {
        problem = problem
            .with_W(parse_matrix(node, "W", &base, &label)?)
            .map_err(bad)?;
    }
    if let Some(node) = table.get("D0") {
        problem = problem
            .with_D0(parse_matrix(node, "D0", &base, &label)?)
            .map_err(bad)?;
    }
    Ok(problem)
}

/// Load a policy file `{"K": ..., "Sigma": ...}` and check it against the problem.
#[allow(non_snake_case)]
pub fn load_policy(path: &Path, problem: &Lqc) -> CliResult<GaussianPolicy> {
    let label = path.display().to_string();
    let table = read_table(path)?;
    check_keys(&table, &["K", "Sigma", "meta"], &label)?;
    let base = base_dir(path);
    let K = parse_matrix(required(&table, "K", &label)?, "K", &base, &label)?;
    let Sigma = parse_matrix(required(&table, "Sigma", &label)?, "Sigma", &base, &label)?;
    let bad = |e: lqc::ProblemError| CliError::input(format!("{label}: {e}"));
    GaussianPolicy::new_for(problem, K, Sigma).map_err(bad)
}
