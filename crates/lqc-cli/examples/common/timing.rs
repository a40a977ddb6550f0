//! Helpers shared by the benchmark examples: `.npy` reading and timing.
#![allow(dead_code)]

use std::path::Path;
use std::time::Instant;

use faer::Mat;

/// Read a 2-D f64 `.npy` file (C or Fortran order).
pub fn read(path: &Path) -> Mat<f64> {
    let f = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let npy = npyz::NpyFile::new(std::io::BufReader::new(f)).unwrap();
    let shape = npy.shape().to_vec();
    let (r, c) = (shape[0] as usize, shape[1] as usize);
    let fortran = npy.order() == npyz::Order::Fortran;
    let data: Vec<f64> = npy.into_vec().unwrap();
    Mat::from_fn(r, c, |i, j| {
        if fortran {
            data[j * r + i]
        } else {
            data[i * c + j]
        }
    })
}

/// Median of a sample.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Run `f` `reps` times: the times and the last result.
pub fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> (Vec<f64>, T) {
    let mut times = Vec::with_capacity(reps);
    let mut last = None;
    for _ in 0..reps {
        let t = Instant::now();
        let out = f();
        times.push(t.elapsed().as_secs_f64());
        last = Some(out);
    }
    (times, last.unwrap())
}
