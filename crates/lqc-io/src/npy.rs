//! `.npy` matrices (f64, C or Fortran order) in and out.

use std::fs::File;
use std::io::{BufReader, Write};
use std::path::Path;

use faer::Mat;
use npyz::WriterBuilder;

use crate::error::{UserError, UserResult};

/// Read a 2-D f64 `.npy` file (a 0-D scalar is a 1×1 matrix; 1-D arrays are rejected as ambiguous).
///
/// `what` names the matrix for error messages (e.g. `"P.json: B"`).
pub fn read_matrix(path: &Path, what: &str) -> UserResult<Mat<f64>> {
    let label = format!("{what}: {}", path.display());
    let size = regular_file(path, &label)?;
    let header_end = check_header(path, &label, size)?;
    let file = File::open(path).map_err(|e| {
        UserError::input(format!(
            "{what}: cannot open {}: {}",
            path.display(),
            io_reason(&e)
        ))
    })?;
    let npy = npyz::NpyFile::new(BufReader::new(file)).map_err(|e| {
        UserError::input(format!(
            "{label} is not a valid .npy file: {}",
            one_line(&e.to_string())
        ))
    })?;
    let shape = npy.shape().to_vec();
    let order = npy.order();
    let dtype = npy.dtype();
    let (rows, cols) = match shape.as_slice() {
        [r, c] => (*r, *c),
        [] => (1, 1),
        other => {
            return Err(UserError::input(format!(
                "{what}: {} has {} dimensions {:?}, expected a 2-D matrix",
                path.display(),
                other.len(),
                other
            )))
        }
    };
    let descr = match &dtype {
        npyz::DType::Plain(t) => t.to_string(),
        other => other.descr().to_string(),
    };
    if !matches!(descr.as_str(), "<f8" | ">f8" | "=f8") {
        return Err(UserError::input(format!(
            "{label}: the values are {}; expected float64 (<f8)",
            dtype_name(&descr)
        )));
    }
    // The shape is checked against what the file holds before anything is allocated.
    let values = (rows as u128) * (cols as u128);
    let held = (size.saturating_sub(header_end)) as u128 / 8;
    if values > held {
        return Err(UserError::input(format!(
            "{label}: the header declares shape {rows}x{cols} ({values} values) but the file holds {held}"
        )));
    }
    let (rows, cols) = (rows as usize, cols as usize);
    crate::memory::require(16.0 * values as f64, &format!("reading {label}"))?;
    let data: Vec<f64> = npy.into_vec::<f64>().map_err(|e| {
        UserError::input(format!(
            "{label}: cannot read its values: {}",
            one_line(&e.to_string())
        ))
    })?;
    if data.len() != rows * cols {
        return Err(UserError::input(format!(
            "{label} is truncated: {} values for shape {rows}x{cols}",
            data.len()
        )));
    }
    Ok(match order {
        // faer copies the row-major view in cache-sized blocks.
        npyz::Order::C => faer::MatRef::from_row_major_slice(&data, rows, cols).to_owned(),
        npyz::Order::Fortran => faer::MatRef::from_column_major_slice(&data, rows, cols).to_owned(),
    })
}

/// Write a matrix as a C-order f64 `.npy` file.
pub fn write_matrix(path: &Path, m: &Mat<f64>) -> UserResult<()> {
    let fail =
        |e: std::io::Error| UserError::failure(format!("cannot write {}: {e}", path.display()));
    let mut atomic = crate::atomic::AtomicFile::create(path)?;
    let mut file = std::io::BufWriter::new(&mut atomic);
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[m.nrows() as u64, m.ncols() as u64])
        .writer(&mut file)
        .begin_nd()
        .map_err(fail)?;
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            w.push(&m[(i, j)]).map_err(fail)?;
        }
    }
    w.finish().map_err(fail)?;
    file.flush().map_err(fail)?;
    drop(file);
    atomic.commit()
}

/// Check that `path` is a regular file (not a folder, a FIFO, a device or a socket, which
/// could block or never end) and return its size in bytes.
pub fn regular_file(path: &Path, label: &str) -> UserResult<u64> {
    let meta = std::fs::metadata(path)
        .map_err(|e| UserError::input(format!("{label}: cannot read: {}", io_reason(&e))))?;
    let kind = meta.file_type();
    if kind.is_file() {
        return Ok(meta.len());
    }
    let what = if kind.is_dir() {
        "a folder"
    } else {
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            if kind.is_fifo() {
                "a FIFO (named pipe)"
            } else if kind.is_socket() {
                "a socket"
            } else if kind.is_char_device() || kind.is_block_device() {
                "a device"
            } else {
                "not a regular file"
            }
        }
        #[cfg(not(unix))]
        {
            "not a regular file"
        }
    };
    Err(UserError::input(format!(
        "{label}: is {what}, not a regular file"
    )))
}

/// Check the `.npy` preamble before the reader sees it: the magic string, a known
/// version, and a header length within the file. Returns where the data start.
fn check_header(path: &Path, label: &str, size: u64) -> UserResult<u64> {
    use std::io::Read;
    let mut head = [0u8; 12];
    let mut f = File::open(path)
        .map_err(|e| UserError::input(format!("{label}: cannot open: {}", io_reason(&e))))?;
    let got = f
        .read(&mut head)
        .map_err(|e| UserError::input(format!("{label}: cannot read: {}", io_reason(&e))))?;
    if got < 10 || &head[..6] != b"\x93NUMPY" {
        return Err(UserError::input(format!(
            "{label} is not a .npy file (no \\x93NUMPY magic string)"
        )));
    }
    let (len, start) = match head[6] {
        1 => (u16::from_le_bytes([head[8], head[9]]) as u64, 10u64),
        2 | 3 if got >= 12 => (
            u32::from_le_bytes([head[8], head[9], head[10], head[11]]) as u64,
            12,
        ),
        v => {
            return Err(UserError::input(format!(
                "{label}: unsupported .npy version {v}"
            )))
        }
    };
    if start + len > size {
        return Err(UserError::input(format!(
            "{label}: the header declares {len} bytes but the file has {size}"
        )));
    }
    Ok(start + len)
}

/// A numpy type string in words: `float32 (<f4)`.
fn dtype_name(descr: &str) -> String {
    let kind = match descr.trim_start_matches(['<', '>', '=', '|']) {
        "f4" => "float32",
        "f2" => "float16",
        "i8" => "int64",
        "i4" => "int32",
        "i2" => "int16",
        "i1" => "int8",
        "u8" => "uint64",
        "u4" => "uint32",
        "u1" => "uint8",
        "b1" => "bool",
        "c16" => "complex128",
        "c8" => "complex64",
        _ => "",
    };
    if kind.is_empty() {
        format!("of type {descr}")
    } else {
        format!("{kind} ({descr})")
    }
}

/// An error message on one line.
pub fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// A short reason for an I/O error ("no such file", ...).
pub fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".to_string(),
        std::io::ErrorKind::PermissionDenied => "permission denied".to_string(),
        _ => e.to_string(),
    }
}
