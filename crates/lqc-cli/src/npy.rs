//! `.npy` matrices (f64, C or Fortran order) in and out.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use faer::Mat;
use npyz::WriterBuilder;

use crate::error::{CliError, CliResult};

/// Read a 2-D f64 `.npy` file (a 0-D scalar is a 1×1 matrix; 1-D arrays are rejected as ambiguous).
///
/// `what` names the matrix for error messages (e.g. `"P.json: B"`).
pub fn read_matrix(path: &Path, what: &str) -> CliResult<Mat<f64>> {
    if path.is_dir() {
        return Err(CliError::input(format!(
            "{what}: {} is a folder, not a .npy file",
            path.display()
        )));
    }
    let file = File::open(path).map_err(|e| {
        CliError::input(format!(
            "{what}: cannot open {}: {}",
            path.display(),
            io_reason(&e)
        ))
    })?;
    let npy = npyz::NpyFile::new(BufReader::new(file)).map_err(|e| {
        CliError::input(format!(
            "{what}: {} is not a valid .npy file: {e}",
            path.display()
        ))
    })?;
    let shape = npy.shape().to_vec();
    let order = npy.order();
    let dtype = npy.dtype();
    let (rows, cols) = match shape.as_slice() {
        [r, c] => (*r as usize, *c as usize),
        [] => (1, 1),
        other => {
            return Err(CliError::input(format!(
                "{what}: {} has {} dimensions {:?}, expected a 2-D matrix",
                path.display(),
                other.len(),
                other
            )))
        }
    };
    let data: Vec<f64> = npy.into_vec::<f64>().map_err(|e| {
        CliError::input(format!(
            "{what}: {} must hold float64 values (dtype {dtype:?}): {e}",
            path.display()
        ))
    })?;
    if data.len() != rows * cols {
        return Err(CliError::input(format!(
            "{what}: {} is truncated: {} values for shape {rows}x{cols}",
            path.display(),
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
pub fn write_matrix(path: &Path, m: &Mat<f64>) -> CliResult<()> {
    let fail =
        |e: std::io::Error| CliError::failure(format!("cannot write {}: {e}", path.display()));
    let mut file = std::io::BufWriter::new(File::create(path).map_err(fail)?);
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
    Ok(())
}

/// A short reason for an I/O error ("no such file", ...).
pub fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".to_string(),
        std::io::ErrorKind::PermissionDenied => "permission denied".to_string(),
        _ => e.to_string(),
    }
}
