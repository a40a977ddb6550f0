//! The tables of a sweep, rebuilt from the run files on disk (so a local sweep, a Dask
//! sweep and a resumed sweep write the same tables): `iterations.csv`, one row per job and
//! iterate, and `jobs.csv`, one row per job with its summary.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::Value;

use super::spec::Sweep;
use lqc_io::error::UserResult;

/// Error levels of `jobs.csv`'s `iterations_to_…` columns.
pub const LEVELS: [(&str, f64); 2] = [("iterations_to_1e-6", 1e-6), ("iterations_to_1e-12", 1e-12)];

/// Errors at or below this are rounding, not convergence: the observed rate ignores them.
pub const RATE_FLOOR: f64 = 1e-13;

/// Columns of each iterate in `iterations.csv`, after the job's keys.
const ITERATION_COLUMNS: [&str; 8] = [
    "iter",
    "cost",
    "normalized_error",
    "grad_norm_K",
    "grad_norm_Sigma",
    "samples",
    "stage",
    "seconds",
];

/// A CSV field: a JSON value's text (numbers as written in the run file), quoted if needed.
pub fn field(v: Option<&Value>) -> String {
    let s = match v {
        None | Some(Value::Null) => String::new(),
        Some(Value::String(s)) => s.clone(),
        Some(other) => other.to_string(),
    };
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s
    }
}

/// `(iter, normalized error)` of the records of a run's last stage (all of them if the run
/// was not annealed: earlier stages measure against their own discount's optimum).
pub fn final_stage(run: &Value) -> Vec<(usize, f64)> {
    let iters = run["iterations"].as_array().cloned().unwrap_or_default();
    let last = iters.iter().filter_map(|r| r["stage"].as_u64()).max();
    iters
        .iter()
        .filter(|r| last.is_none() || r["stage"].as_u64() == last)
        .filter_map(|r| {
            Some((
                r["iter"].as_u64()? as usize,
                r["normalized_error"].as_f64()?,
            ))
        })
        .collect()
}

/// The observed linear rate: over the iterates above [`RATE_FLOOR`], the geometric-mean
/// ratio `(e_b / e_a)^(1/(b - a))` of the second half (the asymptotic regime, past the
/// transient); `None` with fewer than three such iterates.
pub fn observed_rate(errors: &[(usize, f64)]) -> Option<f64> {
    let above: Vec<(usize, f64)> = errors
        .iter()
        .copied()
        .filter(|(_, e)| e.abs() > RATE_FLOOR)
        .collect();
    if above.len() < 3 {
        return None;
    }
    let (a, b) = (above[above.len() / 2 - 1], above[above.len() - 1]);
    (b.0 > a.0).then(|| (b.1.abs() / a.1.abs()).powf(1.0 / (b.0 - a.0) as f64))
}

/// `jobs.csv`'s summary of one run file.
fn summary(run: &Value) -> Vec<String> {
    let errors = final_stage(run);
    let last = run["iterations"].as_array().and_then(|a| a.last());
    let mut row = vec![field(last.map(|r| &r["normalized_error"]))];
    for (_, level) in LEVELS {
        let hit = errors.iter().find(|(_, e)| *e <= level).map(|(t, _)| *t);
        row.push(hit.map(|t| t.to_string()).unwrap_or_default());
    }
    row.push(
        observed_rate(&errors)
            .map(|r| format!("{r:.6e}"))
            .unwrap_or_default(),
    );
    row.push(
        run["iterations"]
            .as_array()
            .map_or(0, |a| a.len().saturating_sub(1))
            .to_string(),
    );
    row.push(field(last.map(|r| &r["seconds"])));
    row.push(field(Some(&run["stop"]["reason"])));
    row.push(field(run["stop"].get("message")));
    row
}

/// The `(iter, normalized error)` series of each job's last stage (`None`: not done), for
/// the plots.
pub type Errors = Vec<Option<Vec<(usize, f64)>>>;

/// Write `iterations.csv` and `jobs.csv` in `dir` for the jobs of `sweep`, whose run files
/// `load(i)` reads (`None`: not done); returns each job's errors and the text of
/// `jobs.csv` (for the report).
pub fn write(
    dir: &Path,
    sweep: &Sweep,
    load: &dyn Fn(usize) -> Option<Value>,
) -> UserResult<(Errors, String)> {
    let keys = |i: usize| -> Vec<String> {
        sweep
            .columns
            .iter()
            .map(|c| field(sweep.jobs[i].keys.get(c)))
            .collect()
    };
    let mut its = sweep.columns.join(",");
    for c in ITERATION_COLUMNS {
        let _ = write!(its, ",{c}");
    }
    its.push('\n');
    let mut jobs = format!("id,{}", sweep.columns.join(","));
    for c in ["final_error"]
        .into_iter()
        .chain(LEVELS.map(|l| l.0))
        .chain(["rate", "iterations_done", "seconds", "stop", "error"])
    {
        let _ = write!(jobs, ",{c}");
    }
    jobs.push('\n');
    let mut errors = Vec::with_capacity(sweep.jobs.len());
    for i in 0..sweep.jobs.len() {
        let k = keys(i).join(",");
        let Some(run) = load(i) else {
            let _ = writeln!(jobs, "{},{k},,,,,,,not_run,", sweep.jobs[i].id);
            errors.push(None);
            continue;
        };
        errors.push(Some(final_stage(&run)));
        let run = &run;
        let _ = writeln!(jobs, "{},{k},{}", sweep.jobs[i].id, summary(run).join(","));
        for r in run["iterations"].as_array().into_iter().flatten() {
            let mut line = k.clone();
            for c in ITERATION_COLUMNS {
                line.push(',');
                line.push_str(&field(r.get(c)));
            }
            its.push_str(&line);
            its.push('\n');
        }
    }
    lqc_io::atomic::write_entry(&dir.join("iterations.csv"), its.as_bytes())?;
    lqc_io::atomic::write_entry(&dir.join("jobs.csv"), jobs.as_bytes())?;
    Ok((errors, jobs))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A geometric sequence e_t = 0.5^t has rate 0.5; errors at the floor are ignored.
    #[test]
    fn observed_rate_of_a_geometric_sequence() {
        let mut e: Vec<(usize, f64)> = (0..30).map(|t| (t, 0.5f64.powi(t as i32))).collect();
        e.extend((30..40).map(|t| (t, 1e-16)));
        let r = observed_rate(&e).unwrap();
        assert!((r - 0.5).abs() < 1e-12, "{r}");
        assert_eq!(observed_rate(&e[..2]), None);
    }

    #[test]
    fn fields_are_quoted_when_needed() {
        assert_eq!(field(Some(&Value::String("a,b".into()))), "\"a,b\"");
        assert_eq!(field(Some(&serde_json::json!(0.5))), "0.5");
        assert_eq!(field(None), "");
    }
}
