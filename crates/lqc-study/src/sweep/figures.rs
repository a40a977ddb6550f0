//! The plots of a sweep: per group of jobs, the median and the 10–90% band over seeds of
//! the normalized error against iteration, one line per value of the line key.
//!
//! Seeds (`seed`, `run_seed`) are what a band is over; the line key is `[plot] line`, else
//! `tau`, else `algorithm`, else the first varying key; every other key that varies
//! makes a group (one figure per combination of its values).

use std::collections::BTreeMap;
use std::path::Path;

use super::spec::Sweep;
use super::tables::{field, Errors};
use crate::plot::{plot_bands_linear, Band};
use lqc_io::error::{UserError, UserResult};

/// The keys a band is taken over.
pub const SEED_KEYS: [&str; 2] = ["seed", "run_seed"];

/// The `q`-quantile of sorted `v` (linear interpolation between order statistics).
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let h = q * (v.len() - 1) as f64;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    v[lo] + (h - lo as f64) * (v[hi] - v[lo])
}

/// The columns whose value differs between jobs.
fn varying(sweep: &Sweep) -> Vec<String> {
    sweep
        .columns
        .iter()
        .filter(|c| {
            let mut values = sweep.jobs.iter().map(|j| field(j.keys.get(*c)));
            let first = values.next();
            values.any(|v| Some(v) != first)
        })
        .cloned()
        .collect()
}

/// The line key (see the module documentation).
pub fn line_key(sweep: &Sweep) -> UserResult<Option<String>> {
    let vary = varying(sweep);
    if let Some(line) = &sweep.plot.line {
        if !sweep.columns.contains(line) {
            return Err(UserError::input(format!(
                "[plot] line = {line:?}: not a key of the sweep (keys: {})",
                sweep.columns.join(", ")
            )));
        }
        return Ok(Some(line.clone()));
    }
    Ok(["tau", "algorithm"]
        .iter()
        .map(|s| s.to_string())
        .find(|k| vary.contains(k))
        .or_else(|| {
            vary.iter()
                .find(|k| !SEED_KEYS.contains(&k.as_str()))
                .cloned()
        }))
}

/// A file-name-safe form of `key=value` pairs.
fn slug(parts: &[(String, String)]) -> String {
    if parts.is_empty() {
        return "all".into();
    }
    parts
        .iter()
        .map(|(k, v)| format!("{k}{v}"))
        .collect::<Vec<_>>()
        .join("_")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || ".-_".contains(c) {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// Median and 10–90% band per iteration of the runs' normalized errors.
fn band(label: String, runs: &[Vec<(usize, f64)>]) -> Band {
    let len = runs.iter().map(Vec::len).max().unwrap_or(0);
    let mut points = Vec::with_capacity(len);
    for t in 0..len {
        let mut at: Vec<f64> = runs
            .iter()
            .filter_map(|r| r.get(t).map(|p| p.1.abs()))
            .collect();
        if at.is_empty() {
            continue;
        }
        at.sort_by(f64::total_cmp);
        let x = runs.iter().find_map(|r| r.get(t)).map_or(t, |p| p.0) as f64;
        points.push((
            x,
            quantile(&at, 0.5),
            quantile(&at, 0.1),
            quantile(&at, 0.9),
        ));
    }
    Band { label, points }
}

/// A group's `(key, value)` pairs.
type Group = Vec<(String, String)>;
/// A line's label and its runs' `(iter, normalized error)` series.
type Line = (String, Vec<Vec<(usize, f64)>>);

/// Write `plots/<group>.svg` and `.png` in `dir`; returns the stems written.
pub fn write(dir: &Path, sweep: &Sweep, errors: &Errors) -> UserResult<Vec<String>> {
    let line = line_key(sweep)?;
    let mut groups: Vec<String> = varying(sweep)
        .into_iter()
        .filter(|k| Some(k) != line.as_ref() && !SEED_KEYS.contains(&k.as_str()))
        .collect();
    // A key set by the others (e.g. `iterations` per `algorithm`) splits no group: drop it.
    let distinct = |keys: &[String]| {
        let mut seen: Vec<Vec<String>> = sweep
            .jobs
            .iter()
            .map(|j| keys.iter().map(|k| field(j.keys.get(k))).collect())
            .collect();
        seen.sort();
        seen.dedup();
        seen.len()
    };
    for i in (0..groups.len()).rev() {
        let mut without = groups.clone();
        without.remove(i);
        if distinct(&without) == distinct(&groups) {
            groups = without;
        }
    }
    // group → line value → runs (spec order within each).
    let mut by_group: BTreeMap<Group, Vec<Line>> = BTreeMap::new();
    for (job, errors) in sweep.jobs.iter().zip(errors) {
        let Some(errors) = errors.clone().filter(|e| !e.is_empty()) else {
            continue;
        };
        let g: Vec<(String, String)> = groups
            .iter()
            .map(|k| (k.clone(), field(job.keys.get(k))))
            .collect();
        let label = match &line {
            Some(k) => format!("{k} = {}", field(job.keys.get(k))),
            None => sweep.name.clone(),
        };
        let lines = by_group.entry(g).or_default();
        match lines.iter_mut().find(|(l, _)| *l == label) {
            Some((_, rs)) => rs.push(errors),
            None => lines.push((label, vec![errors])),
        }
    }
    let plots = dir.join("plots");
    if !by_group.is_empty() {
        std::fs::create_dir_all(&plots)
            .map_err(|e| UserError::failure(format!("cannot create {}: {e}", plots.display())))?;
    }
    let mut stems = Vec::new();
    for (g, lines) in &by_group {
        let bands: Vec<Band> = lines
            .iter()
            .map(|(label, rs)| band(format!("{label} ({} runs)", rs.len()), rs))
            .collect();
        let what: Vec<String> = g.iter().map(|(k, v)| format!("{k} = {v}")).collect();
        let title = if what.is_empty() {
            format!("{}: median and 10-90% over seeds", sweep.name)
        } else {
            format!("{} ({}): median, 10-90%", sweep.name, what.join(", "))
        };
        // Two groups whose names map to one file name (`a+b`, `a-b`) get distinct files.
        let base = slug(g);
        let mut stem = base.clone();
        let mut n = 1;
        while stems.contains(&stem) {
            n += 1;
            stem = format!("{base}-{n}");
        }
        plot_bands_linear(&plots, &stem, &title, "iteration", &bands)?;
        stems.push(stem);
    }
    // Plots of an earlier spec in the same folder are not this sweep's: remove them.
    if let Ok(entries) = std::fs::read_dir(&plots) {
        for e in entries.flatten() {
            let p = e.path();
            let ours = p
                .file_stem()
                .and_then(|s| s.to_str())
                .is_some_and(|s| stems.iter().any(|t| t == s));
            let figure = matches!(p.extension().and_then(|x| x.to_str()), Some("png" | "svg"));
            if figure && !ours {
                let _ = std::fs::remove_file(&p);
            }
        }
    }
    Ok(stems)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert!((quantile(&v, 0.1) - 1.4).abs() < 1e-12);
        assert_eq!(quantile(&[7.0], 0.9), 7.0);
    }

    #[test]
    fn slugs_are_file_names() {
        assert_eq!(slug(&[]), "all");
        assert_eq!(
            slug(&[
                ("n".into(), "50".into()),
                ("file".into(), "a/b c.json".into())
            ]),
            "n50_filea-b-c.json"
        );
    }
}
