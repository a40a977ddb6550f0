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
    drop(npy);
    read_values(path, &label, header_end, rows, cols, &descr, order)
}

/// The `rows x cols` f64 values after the header (at byte `header_end`), read straight
/// into one `Vec<f64>` (16 bytes a value at the peak, with the matrix) and byte-swapped in
/// place where the file's byte order is not this machine's, then laid out in tiles
/// ([`from_row_major`]): `npyz`'s element-by-element reader costs a medium problem's
/// evaluation a noticeable part of its time (BENCHMARKS.md "Design choices and what they
/// buy").
fn read_values(
    path: &Path,
    label: &str,
    header_end: u64,
    rows: usize,
    cols: usize,
    descr: &str,
    order: npyz::Order,
) -> UserResult<Mat<f64>> {
    use std::io::{Read, Seek, SeekFrom};
    let cannot = |e: std::io::Error| {
        UserError::input(format!(
            "{label}: cannot read its values: {}",
            io_reason(&e)
        ))
    };
    let swapped = match descr {
        ">f8" => cfg!(target_endian = "little"),
        "=f8" => false,
        _ => cfg!(target_endian = "big"),
    };
    let mut file = File::open(path).map_err(cannot)?;
    file.seek(SeekFrom::Start(header_end)).map_err(cannot)?;
    let total = rows * cols;
    let mut data = vec![0f64; total];
    file.read_exact(bytemuck::cast_slice_mut(&mut data))
        .map_err(|e| {
            if e.kind() == std::io::ErrorKind::UnexpectedEof {
                UserError::input(format!(
                    "{label} is truncated: fewer than {total} values for shape {rows}x{cols}"
                ))
            } else {
                cannot(e)
            }
        })?;
    if swapped {
        for x in &mut data {
            *x = f64::from_bits(x.to_bits().swap_bytes());
        }
    }
    Ok(match order {
        npyz::Order::C => from_row_major(&data, rows, cols),
        npyz::Order::Fortran => faer::MatRef::from_column_major_slice(&data, rows, cols).to_owned(),
    })
}

/// The matrix whose rows are stored one after the other in `data`, copied in 32×32 tiles
/// (both a tile's rows in `data` and its columns in the matrix stay in the first-level
/// cache). faer's `to_owned` of the row-major view went entry by entry through `from_fn`:
/// 0.17 s of `lqc evaluate`'s 0.5 s of loading at n = 2000.
fn from_row_major(data: &[f64], rows: usize, cols: usize) -> Mat<f64> {
    const TILE: usize = 32;
    let mut m = Mat::<f64>::zeros(rows, cols);
    for j0 in (0..cols).step_by(TILE) {
        for i0 in (0..rows).step_by(TILE) {
            let i1 = (i0 + TILE).min(rows);
            for j in j0..(j0 + TILE).min(cols) {
                let column = m
                    .as_mut()
                    .col_mut(j)
                    .try_as_col_major_mut()
                    .expect("faer columns are contiguous")
                    .as_slice_mut();
                for (i, x) in (i0..i1).zip(&mut column[i0..i1]) {
                    *x = data[i * cols + j];
                }
            }
        }
    }
    m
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A version-1 `.npy` file with the given dtype and order and raw value bytes.
    fn npy_file(
        dir: &Path,
        name: &str,
        descr: &str,
        fortran: bool,
        shape: &str,
        values: &[u8],
    ) -> std::path::PathBuf {
        let mut header = format!(
            "{{'descr': '{descr}', 'fortran_order': {}, 'shape': ({shape}), }}",
            if fortran { "True" } else { "False" }
        );
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend((header.len() as u16).to_le_bytes());
        bytes.extend(header.as_bytes());
        bytes.extend(values);
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    }

    #[test]
    fn every_byte_order_and_layout_reads_the_same_matrix() {
        let dir = tempfile::tempdir().unwrap();
        // M = [[1, 2, 3], [4, 5, 6]] + 0.1 (not exact in binary: every bit is read).
        let m = |i: usize, j: usize| (3 * i + j + 1) as f64 + 0.1;
        let c_order: Vec<f64> = (0..2).flat_map(|i| (0..3).map(move |j| m(i, j))).collect();
        let f_order: Vec<f64> = (0..3).flat_map(|j| (0..2).map(move |i| m(i, j))).collect();
        let le = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let be = |v: &[f64]| v.iter().flat_map(|x| x.to_be_bytes()).collect::<Vec<u8>>();
        for (name, descr, fortran, bytes) in [
            ("c_le.npy", "<f8", false, le(&c_order)),
            ("c_be.npy", ">f8", false, be(&c_order)),
            ("f_le.npy", "<f8", true, le(&f_order)),
            ("f_be.npy", ">f8", true, be(&f_order)),
        ] {
            let path = npy_file(dir.path(), name, descr, fortran, "2, 3", &bytes);
            let got = read_matrix(&path, "M").unwrap();
            assert_eq!(got.shape(), (2, 3), "{name}");
            for i in 0..2 {
                for j in 0..3 {
                    assert_eq!(
                        got[(i, j)].to_bits(),
                        m(i, j).to_bits(),
                        "{name} ({i}, {j})"
                    );
                }
            }
        }
        // A file shorter than its shape is refused by name.
        let path = npy_file(
            dir.path(),
            "short.npy",
            "<f8",
            false,
            "2, 3",
            &le(&c_order[..5]),
        );
        let e = read_matrix(&path, "M").unwrap_err().to_string();
        assert!(e.contains("short.npy") && e.contains("6 values"), "{e}");
        // What this module writes, it reads back bit for bit (1000 values: one block).
        let big = Mat::from_fn(40, 25, |i, j| ((i * 25 + j) as f64).sqrt() - 3.3);
        let path = dir.path().join("w.npy");
        write_matrix(&path, &big).unwrap();
        assert!(read_matrix(&path, "W").unwrap() == big);
    }
}
