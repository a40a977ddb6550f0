//! JSON output: matrices as lists of rows, one row per line; keys in insertion order.

use std::io::Write;
use std::path::Path;

use faer::MatRef;
use serde_json::{Map, Value};

use crate::error::{UserError, UserResult};

/// A matrix as a JSON list of rows. Non-finite entries are an internal error
/// (the library never returns them), reported instead of printed.
pub fn matrix(m: MatRef<'_, f64>) -> UserResult<Value> {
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
pub fn number(v: f64) -> UserResult<Value> {
    serde_json::Number::from_f64(v)
        .map(Value::Number)
        .ok_or_else(|| {
            UserError::input(format!(
                "a result overflows f64 ({v}): the problem's scale is beyond double precision"
            ))
        })
}

/// An ordered JSON object under construction (for the large outputs of `solve` and
/// `evaluate`, see [`crate::json_stream::JsonStream`]).
#[derive(Default)]
pub struct Object(pub Map<String, Value>);

impl Object {
    /// Empty object.
    pub fn new() -> Self {
        Self(Map::new())
    }
    /// Empty object with room for `n` keys (a run's records: no regrowth of the map).
    pub fn with_capacity(n: usize) -> Self {
        Self(Map::with_capacity(n))
    }
    /// Add a finite number.
    pub fn num(&mut self, key: &str, v: f64) -> UserResult<&mut Self> {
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

/// `n` spaces.
fn pad(out: &mut String, n: usize) {
    const SPACES: &str = "                                ";
    let mut left = n;
    while left > 0 {
        let take = left.min(SPACES.len());
        out.push_str(&SPACES[..take]);
        left -= take;
    }
}

/// [`render`] of the object `v`, except that the value of its member `key` is written by
/// `member(indent, out)` (which must write what [`render`] would for it): a run's history
/// goes straight from its records to text, without a `Value` per record.
pub fn render_object_with(
    v: &Value,
    key: &str,
    mut member: impl FnMut(usize, &mut String) -> UserResult<()>,
) -> UserResult<String> {
    let mut out = String::new();
    match v {
        Value::Object(map) if !map.is_empty() => {
            out.push_str("{\n");
            let last = map.len() - 1;
            for (i, (k, val)) in map.iter().enumerate() {
                pad(&mut out, 2);
                push_string(k, &mut out);
                out.push_str(": ");
                if k == key {
                    member(2, &mut out)?;
                } else {
                    render_into(val, 2, &mut out);
                }
                if i != last {
                    out.push(',');
                }
                out.push('\n');
            }
            out.push('}');
        }
        other => render_into(other, 0, &mut out),
    }
    out.push('\n');
    Ok(out)
}

/// Writes the members of one object as [`render`] does at `indent` (an object's own
/// indentation): `{`, then each `"key": value` on its own line, then `}`.
pub struct ObjectWriter<'a> {
    out: &'a mut String,
    indent: usize,
    first: bool,
    keys: &'a mut KeyLines,
}

/// The text before each member's value, `{` or `,`, the line break, the indentation and the
/// quoted key, kept by key and indentation for objects written many times with the same
/// keys (a run's records: ~200 instructions a member saved).
#[derive(Default)]
pub struct KeyLines(Vec<(bool, usize, String, String)>);

impl<'a> ObjectWriter<'a> {
    /// Open an object at `indent`, its key lines kept in `keys`.
    pub fn open(out: &'a mut String, indent: usize, keys: &'a mut KeyLines) -> Self {
        Self {
            out,
            indent,
            first: true,
            keys,
        }
    }

    fn key(&mut self, key: &str) {
        let (first, indent) = (self.first, self.indent);
        self.first = false;
        let found = self
            .keys
            .0
            .iter()
            .find(|(f, i, k, _)| *f == first && *i == indent && k == key);
        if let Some((_, _, _, line)) = found {
            self.out.push_str(line);
            return;
        }
        let mut line = String::from(if first { "{\n" } else { ",\n" });
        pad(&mut line, indent + 2);
        push_string(key, &mut line);
        line.push_str(": ");
        self.out.push_str(&line);
        self.keys.0.push((first, indent, key.to_string(), line));
    }

    /// A finite number (the shortest round trip, as serde_json prints it); the
    /// [`number`] error otherwise.
    pub fn num(&mut self, key: &str, v: f64) -> UserResult<&mut Self> {
        number(v)?;
        self.key(key);
        self.out.push_str(zmij::Buffer::new().format_finite(v));
        Ok(self)
    }

    /// A count.
    pub fn int(&mut self, key: &str, v: u64) -> &mut Self {
        self.key(key);
        // Decimal digits, as serde_json (itoa) prints an integer.
        let mut digits = [0u8; 20];
        let (mut i, mut v) = (digits.len(), v);
        loop {
            i -= 1;
            digits[i] = b'0' + (v % 10) as u8;
            v /= 10;
            if v == 0 {
                break;
            }
        }
        self.out
            .push_str(std::str::from_utf8(&digits[i..]).expect("ASCII digits"));
        self
    }

    /// Any JSON value, rendered as [`render`] does inside this object.
    pub fn val(&mut self, key: &str, v: &Value) -> &mut Self {
        self.key(key);
        render_into(v, self.indent + 2, self.out);
        self
    }

    /// Close the object (`{}` if it has no members).
    pub fn close(self) {
        if self.first {
            self.out.push_str("{}");
        } else {
            self.out.push('\n');
            pad(self.out, self.indent);
            self.out.push('}');
        }
    }
}

fn render_into(v: &Value, indent: usize, out: &mut String) {
    match v {
        Value::Object(map) if !map.is_empty() => {
            out.push_str("{\n");
            let last = map.len() - 1;
            for (i, (k, val)) in map.iter().enumerate() {
                pad(out, indent + 2);
                push_string(k, out);
                out.push_str(": ");
                render_into(val, indent + 2, out);
                if i != last {
                    out.push(',');
                }
                out.push('\n');
            }
            pad(out, indent);
            out.push('}');
        }
        Value::Array(a) if !is_flat(v) && !a.is_empty() => {
            out.push_str("[\n");
            let last = a.len() - 1;
            for (i, val) in a.iter().enumerate() {
                pad(out, indent + 2);
                render_into(val, indent + 2, out);
                if i != last {
                    out.push(',');
                }
                out.push('\n');
            }
            pad(out, indent);
            out.push(']');
        }
        Value::Array(a) => {
            out.push('[');
            let mut buf = zmij::Buffer::new();
            for (i, val) in a.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                push_scalar(val, &mut buf, out);
            }
            out.push(']');
        }
        other => push_scalar(other, &mut zmij::Buffer::new(), out),
    }
}

/// A number, string, boolean or null as serde_json prints it, without an allocation for
/// a number (a run's history is thousands of records of numbers).
fn push_scalar(v: &Value, buf: &mut zmij::Buffer, out: &mut String) {
    match v {
        // Shortest round-trip representation (serde_json's own, through zmij).
        Value::Number(x) if x.is_f64() => match x.as_f64() {
            Some(f) if f.is_finite() => out.push_str(buf.format_finite(f)),
            _ => out.push_str(&v.to_string()),
        },
        Value::String(s) => push_string(s, out),
        other => out.push_str(&other.to_string()),
    }
}

/// A JSON string literal: `s` quoted as is when it needs no escape (serde_json escapes
/// only `"`, `\\` and control characters), else serde_json's escaping.
fn push_string(s: &str, out: &mut String) {
    if s.bytes().all(|b| b >= 0x20 && b != b'"' && b != b'\\') {
        out.push('"');
        out.push_str(s);
        out.push('"');
    } else {
        out.push_str(&Value::String(s.to_string()).to_string());
    }
}

/// Write JSON to `path`, or to stdout when `path` is `None`.
pub fn write_json(path: Option<&Path>, v: &Value) -> UserResult<()> {
    write_text(path, render(v))
}

/// Whether the process started with its stdout (file descriptor 1) closed.
static STDOUT_CLOSED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Call first in `main`: whether the process started with its stdout closed
/// (`lqc solve >&-`). Rust's runtime reopens a closed standard descriptor on `/dev/null`
/// (read-write) before `main`, so every write would succeed and the result be lost with
/// exit 0; a result meant for stdout is then an error instead. Told apart from a user's
/// `> /dev/null` (opened write-only) by the descriptor's flags. Linux only
/// (`/proc/self/fd`, `/proc/self/fdinfo`).
pub fn guard_stdout() {
    if !cfg!(target_os = "linux") {
        return;
    }
    let null = std::fs::read_link("/proc/self/fd/1").is_ok_and(|t| t == Path::new("/dev/null"));
    let read_write = std::fs::read_to_string("/proc/self/fdinfo/1").is_ok_and(|info| {
        info.lines()
            .find_map(|l| l.strip_prefix("flags:"))
            .and_then(|f| u32::from_str_radix(f.trim(), 8).ok())
            .is_some_and(|flags| flags & 0o3 == 0o2)
    });
    if null && read_write {
        STDOUT_CLOSED.store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

/// An error if the process started with stdout closed ([`guard_stdout`]): a result meant
/// for stdout has nowhere to go.
pub fn stdout_open() -> UserResult<()> {
    if STDOUT_CLOSED.load(std::sync::atomic::Ordering::Relaxed) {
        return Err(UserError::failure(
            "stdout is closed: the result has nowhere to go (give --output FILE)",
        ));
    }
    Ok(())
}

/// Write rendered text (a run file from [`render_object_with`]) to `path`, or to stdout
/// when `path` is `None`, as [`write_json`] does.
pub fn write_rendered(path: Option<&Path>, text: String) -> UserResult<()> {
    write_text(path, text)
}

fn write_text(path: Option<&Path>, text: String) -> UserResult<()> {
    match path {
        Some(p) => crate::atomic::write_atomic(p, text.as_bytes()),
        None => {
            stdout_open()?;
            let stdout = std::io::stdout();
            let mut lock = stdout.lock();
            lock.write_all(text.as_bytes())
                .and_then(|_| lock.flush())
                .map_err(|e| stdout_error(&e))
        }
    }
}

/// The error for a failed write to stdout. A closed pipe (`lqc solve | head`) is how the
/// reader says it has read enough: the process ends quietly with status 0, as `cat` and
/// `ripgrep` do, instead of reporting an error.
pub fn stdout_error(e: &std::io::Error) -> UserError {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    UserError::failure(format!("cannot write to stdout: {e}"))
}

#[cfg(test)]
mod tests {
    use super::render;
    use serde_json::{json, Value};

    /// The rendering is JSON that reads back as the value, with serde_json's own text for
    /// every scalar (numbers shortest round-trip, strings escaped where serde_json does).
    #[test]
    fn rendering_reads_back_and_prints_scalars_as_serde_json_does() {
        let v = json!({
            "plain": "rpg",
            "quote \" and \\ and \n": "tab\there, control \u{1}, unicode é",
            "numbers": [1.0, -0.1, 1e-300, 6.02e23, 3, -7, 0.30000000000000004],
            "nested": [{"iter": 0, "cost": 12.5, "note": null, "ok": true}, {"x": [[1.5, 2.0], [3.0, 4.25]]}],
            "empty": {}, "none": [],
        });
        let text = render(&v);
        let back: Value = serde_json::from_str(&text).expect("valid JSON");
        assert_eq!(back, v);
        for scalar in [
            json!(0.1),
            json!(-2.5e-7),
            json!(42),
            json!("a\"b"),
            json!("é\u{7f}"),
        ] {
            assert_eq!(render(&scalar).trim_end(), scalar.to_string());
        }
        assert!(text.contains("\"plain\": \"rpg\""));
        // Exponents from 1e16 on carry a sign, as serde_json prints them.
        assert_eq!(json!(6.02e23).to_string(), "6.02e+23");
        assert!(text.contains("[1.0, -0.1, 1e-300, 6.02e+23, 3, -7, 0.30000000000000004]"));
    }
}
