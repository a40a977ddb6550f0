//! JSON output: matrices as lists of rows, one row per line; keys in insertion order.

use std::io::Write;
use std::path::Path;

use faer::MatRef;
use serde_json::{Map, Value};

use crate::error::{CliError, CliResult};

/// A matrix as a JSON list of rows. Non-finite entries are an internal error
/// (the library never returns them), reported instead of printed.
pub fn matrix(m: MatRef<'_, f64>) -> CliResult<Value> {
    let mut rows = Vec::with_capacity(m.nrows());
    for i in 0..m.nrows() {
        let mut row = Vec::with_capacity(m.ncols());
        for j in 0..m.ncols() {
            row.push(number(m[(i, j)])?);
        }
        rows.push(Value::Array(row));
    }
    Ok(Value::Array(rows))
}

/// A finite number as JSON.
pub fn number(v: f64) -> CliResult<Value> {
    serde_json::Number::from_f64(v)
        .map(Value::Number)
        .ok_or_else(|| {
            CliError::failure(format!(
                "internal error: non-finite value {v} in the output"
            ))
        })
}

/// An ordered JSON object under construction. Large matrices can be added with
/// [`Object::mat_direct`]: they are rendered to text at once, where it is called (so a
/// command can render them on one core while the other computes), with no JSON tree of a
/// million numbers.
#[derive(Default)]
pub struct Object(pub Map<String, Value>, Vec<(String, String)>);

impl Object {
    /// Empty object.
    pub fn new() -> Self {
        Self(Map::new(), Vec::new())
    }

    /// Add a matrix as a list of rows, one row a line, rendered now (checked finite).
    /// Keys added this way come after the keys added with the other methods.
    pub fn mat_direct(&mut self, key: &str, m: MatRef<'_, f64>) -> CliResult<&mut Self> {
        let mut out = String::with_capacity(24 * m.nrows() * m.ncols() + 8 * m.nrows() + 8);
        let mut buf = ryu::Buffer::new();
        out.push_str("[\n");
        for i in 0..m.nrows() {
            out.push_str("    [");
            for j in 0..m.ncols() {
                if j > 0 {
                    out.push_str(", ");
                }
                let v = m[(i, j)];
                if !v.is_finite() {
                    number(v)?;
                }
                out.push_str(buf.format_finite(v));
            }
            out.push(']');
            if i + 1 != m.nrows() {
                out.push(',');
            }
            out.push('\n');
        }
        out.push_str("  ]");
        self.1.push((key.to_string(), out));
        Ok(self)
    }

    /// Render as text: the JSON fields, then the direct matrices, in insertion order.
    pub fn render(&self) -> String {
        if self.1.is_empty() {
            return render(&Value::Object(self.0.clone()));
        }
        let mut out =
            String::with_capacity(self.1.iter().map(|(_, t)| t.len() + 16).sum::<usize>() + 1024);
        out.push_str("{\n");
        let mut first = true;
        for (k, v) in &self.0 {
            if !first {
                out.push_str(",\n");
            }
            first = false;
            out.push_str("  ");
            out.push_str(&Value::String(k.clone()).to_string());
            out.push_str(": ");
            render_into(v, 2, &mut out);
        }
        for (k, text) in &self.1 {
            if !first {
                out.push_str(",\n");
            }
            first = false;
            out.push_str("  ");
            out.push_str(&Value::String(k.clone()).to_string());
            out.push_str(": ");
            out.push_str(text);
        }
        out.push_str("\n}\n");
        out
    }
    /// Add a finite number.
    pub fn num(&mut self, key: &str, v: f64) -> CliResult<&mut Self> {
        self.0.insert(key.to_string(), number(v)?);
        Ok(self)
    }
    /// Add a count.
    pub fn int(&mut self, key: &str, v: usize) -> &mut Self {
        self.0.insert(key.to_string(), Value::from(v));
        self
    }
    /// Add any JSON value.
    pub fn val(&mut self, key: &str, v: Value) -> &mut Self {
        self.0.insert(key.to_string(), v);
        self
    }
    /// The JSON value.
    pub fn into_value(self) -> Value {
        Value::Object(self.0)
    }
}

/// Render: objects indented, a list of numbers (a matrix row) on one line.
pub fn render(v: &Value) -> String {
    let mut out = String::new();
    render_into(v, 0, &mut out);
    out.push('\n');
    out
}

fn is_flat(v: &Value) -> bool {
    match v {
        Value::Array(a) => a.iter().all(|x| !x.is_array() && !x.is_object()),
        _ => true,
    }
}

fn render_into(v: &Value, indent: usize, out: &mut String) {
    let pad = |n: usize| " ".repeat(n);
    match v {
        Value::Object(map) if !map.is_empty() => {
            out.push_str("{\n");
            let last = map.len() - 1;
            for (i, (k, val)) in map.iter().enumerate() {
                out.push_str(&pad(indent + 2));
                out.push_str(&Value::String(k.clone()).to_string());
                out.push_str(": ");
                render_into(val, indent + 2, out);
                if i != last {
                    out.push(',');
                }
                out.push('\n');
            }
            out.push_str(&pad(indent));
            out.push('}');
        }
        Value::Array(a) if !is_flat(v) && !a.is_empty() => {
            out.push_str("[\n");
            let last = a.len() - 1;
            for (i, val) in a.iter().enumerate() {
                out.push_str(&pad(indent + 2));
                render_into(val, indent + 2, out);
                if i != last {
                    out.push(',');
                }
                out.push('\n');
            }
            out.push_str(&pad(indent));
            out.push(']');
        }
        Value::Array(a) => {
            out.push('[');
            let mut buf = ryu::Buffer::new();
            for (i, val) in a.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                match val.as_f64() {
                    // Shortest round-trip representation (what serde_json prints, without
                    // an allocation per number).
                    Some(x) if val.is_f64() => out.push_str(buf.format_finite(x)),
                    _ => out.push_str(&val.to_string()),
                }
            }
            out.push(']');
        }
        other => out.push_str(&other.to_string()),
    }
}

/// Write JSON to `path`, or to stdout when `path` is `None`.
pub fn write_json(path: Option<&Path>, v: &Value) -> CliResult<()> {
    write_text(path, render(v))
}

/// Write an [`Object`] (with its direct matrices) to `path` or stdout.
pub fn write_object(path: Option<&Path>, o: &Object) -> CliResult<()> {
    write_text(path, o.render())
}

fn write_text(path: Option<&Path>, text: String) -> CliResult<()> {
    match path {
        Some(p) => std::fs::write(p, text)
            .map_err(|e| CliError::failure(format!("cannot write {}: {e}", p.display()))),
        None => {
            let stdout = std::io::stdout();
            let mut lock = stdout.lock();
            lock.write_all(text.as_bytes())
                .and_then(|_| lock.flush())
                .map_err(|e| CliError::failure(format!("cannot write to stdout: {e}")))
        }
    }
}
