//! JSON written as it is produced: a flat object of numbers and matrices (lists of rows,
//! one row a line), rendered in blocks of rows into a buffered writer. For the commands
//! whose output is large (`solve`, `evaluate`: up to millions of numbers): the text of
//! one matrix at a time in memory, its blocks rendered on all cores.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use faer::MatRef;

use crate::atomic::AtomicFile;
use crate::error::{UserError, UserResult};

/// A JSON object being written to a file or stdout.
pub struct JsonStream {
    out: BufWriter<Sink>,
    target: Option<PathBuf>,
    first: bool,
    number: zmij::Buffer,
}

impl JsonStream {
    /// Start an object in `path` (created or truncated), or on stdout when `None`.
    pub fn create(path: Option<&Path>) -> UserResult<Self> {
        let sink = match path {
            Some(p) => Sink::File(AtomicFile::create(p)?),
            None => {
                crate::output::stdout_open()?;
                Sink::Stdout(Vec::new())
            }
        };
        let mut s = Self {
            out: BufWriter::with_capacity(1 << 20, sink),
            target: path.map(Path::to_path_buf),
            first: true,
            number: zmij::Buffer::new(),
        };
        s.put("{\n")?;
        Ok(s)
    }

    fn io_error(&self, e: std::io::Error) -> UserError {
        match &self.target {
            Some(p) => UserError::failure(format!("cannot write {}: {e}", p.display())),
            None => crate::output::stdout_error(&e),
        }
    }

    fn put(&mut self, text: &str) -> UserResult<()> {
        self.out
            .write_all(text.as_bytes())
            .map_err(|e| self.io_error(e))
    }

    fn key(&mut self, key: &str) -> UserResult<()> {
        let sep = if self.first { "  " } else { ",\n  " };
        self.first = false;
        self.put(sep)?;
        let quoted = serde_json::Value::String(key.to_string()).to_string();
        self.put(&quoted)?;
        self.put(": ")
    }

    /// A finite number (a non-finite one is an internal error, reported, not printed).
    pub fn num(&mut self, key: &str, v: f64) -> UserResult<&mut Self> {
        finite(key, v)?;
        self.key(key)?;
        let text = self.number.format_finite(v).to_string();
        self.put(&text)?;
        Ok(self)
    }

    /// A count.
    pub fn int(&mut self, key: &str, v: usize) -> UserResult<&mut Self> {
        self.key(key)?;
        self.put(&v.to_string())?;
        Ok(self)
    }

    /// A string.
    pub fn text(&mut self, key: &str, v: &str) -> UserResult<&mut Self> {
        self.key(key)?;
        let quoted = serde_json::Value::String(v.to_string()).to_string();
        self.put(&quoted)?;
        Ok(self)
    }

    /// A matrix as a list of rows, one row a line (shortest round-trip numbers). Blocks of
    /// rows are rendered in parallel (formatting the numbers is most of the writing) and
    /// written in order.
    pub fn mat(&mut self, key: &str, m: MatRef<'_, f64>) -> UserResult<&mut Self> {
        use rayon::prelude::*;
        const ROWS: usize = 16;
        self.key(key)?;
        self.put("[\n")?;
        // Groups of 16 blocks: the text of at most 256 rows in memory at a time.
        let blocks: Vec<usize> = (0..m.nrows()).step_by(ROWS).collect();
        for group in blocks.chunks(16) {
            let texts: Vec<UserResult<String>> = group
                .par_iter()
                .map(|&first| render_rows(key, m, first..(first + ROWS).min(m.nrows())))
                .collect();
            for text in texts {
                self.put(&text?)?;
            }
        }
        self.put("  ]")?;
        Ok(self)
    }

    /// Close the object and write it: the file renamed into place, or stdout at once.
    /// Nothing reaches the output before this (an error on the way leaves no partial JSON).
    pub fn finish(mut self) -> UserResult<()> {
        self.put("\n}\n")?;
        self.out.flush().map_err(|e| self.io_error(e))?;
        let target = self.target.clone();
        let sink = self.out.into_inner().map_err(|e| {
            let e = e.into_error();
            match &target {
                Some(p) => UserError::failure(format!("cannot write {}: {e}", p.display())),
                None => crate::output::stdout_error(&e),
            }
        })?;
        match sink {
            Sink::File(f) => f.commit(),
            Sink::Stdout(text) => {
                let stdout = std::io::stdout();
                let mut lock = stdout.lock();
                lock.write_all(&text)
                    .and_then(|_| lock.flush())
                    .map_err(|e| crate::output::stdout_error(&e))
            }
        }
    }
}

/// Rows `rows` of `m`, one a line, each but the matrix's last followed by a comma.
fn render_rows(key: &str, m: MatRef<'_, f64>, rows: std::ops::Range<usize>) -> UserResult<String> {
    let mut number = zmij::Buffer::new();
    let mut text = String::with_capacity(24 * m.ncols() * rows.len() + 8);
    for i in rows {
        text.push_str("    [");
        for j in 0..m.ncols() {
            if j > 0 {
                text.push_str(", ");
            }
            let v = m[(i, j)];
            finite(key, v)?;
            text.push_str(number.format_finite(v));
        }
        text.push(']');
        if i + 1 != m.nrows() {
            text.push(',');
        }
        text.push('\n');
    }
    Ok(text)
}

fn finite(key: &str, v: f64) -> UserResult<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(UserError::input(format!(
            "{key} overflows f64 ({v}): the problem's scale is beyond double precision"
        )))
    }
}

/// Where the text goes: a file written atomically, or a buffer for stdout.
enum Sink {
    File(AtomicFile),
    Stdout(Vec<u8>),
}

impl Write for Sink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            Sink::File(f) => f.write(buf),
            Sink::Stdout(v) => v.write(buf),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Sink::File(f) => f.flush(),
            Sink::Stdout(_) => Ok(()),
        }
    }
}
