//! `lqc experiment model-free`: normalized error against samples for model-free RPG
//! (Algorithm 1) and model-free IPO (LSTD-Q) over several seeds: median and spread.

use std::fmt::Write as _;
use std::time::Instant;

use lqc::model_free::learn_on_problem;
use lqc::settings::{ModelFreeRpgSettings, ModelFreeSettings};
use lqc::{random_problem, RandomSpec, Run as ModelFreeRun, RunSettings};
use serde_json::json;

use super::plot::{plot, Series};
use super::ModelFreeExpArgs;
use crate::error::{CliError, CliResult};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Run the experiment.
pub fn run(args: &ModelFreeExpArgs) -> CliResult<()> {
    let start = Instant::now();
    let dir = &args.output;
    crate::atomic::check_folder(dir, "--output")?;
    let (n, k, pseed) = (4usize, 2usize, 7u64);
    let seeds: Vec<u64> = (0..if args.quick { 2 } else { 5 }).collect();
    // RPG as `lqc model-free` defaults: 1000 perturbations, 500 updates, decay after 200.
    // RPG and IPO with the library's defaults (`lqc model-free`); --quick shortens RPG to
    // 60 updates of 60 perturbations, with the decay after 2/5 of them as the defaults do.
    let defaults = ModelFreeRpgSettings::default();
    let (rpg_iters, rpg_m) = if args.quick {
        (60, 60)
    } else {
        (lqc::settings::MODEL_FREE_RPG_ITERATIONS, defaults.rollouts)
    };
    let rpg = ModelFreeSettings::Rpg(ModelFreeRpgSettings {
        rollouts: rpg_m,
        decay_after: Some(rpg_iters * 2 / 5),
        ..defaults
    });
    let ipo =
        ModelFreeSettings::default_for("ipo").map_err(|e| CliError::failure(e.to_string()))?;
    let problem = random_problem(&RandomSpec::new(n, k, pseed))
        .map_err(|e| CliError::failure(e.to_string()))?;
    let horizon = lqc::model_free::default_horizon(problem.gamma());
    let spec = json!({
        "problem": {"generator": "lqc generate (paper setup, see README)", "n": n, "k": k, "seed": pseed, "gamma": problem.gamma(), "tau": problem.tau()},
        "seeds": seeds, "horizon": horizon,
        "rpg": {"settings": rpg, "iterations": rpg_iters, "steps": "Lemma 4.3 with estimated H_K"},
        "ipo": {"settings": ipo, "iterations": ipo.default_iterations(), "estimator": "LSTD-Q"},
        "rng": format!("run seed s: {}", lqc::model_free::seeds::description()),
        "reporting": "exact normalized error (C - C*)/|C*| of each iterate; the learners see only the simulator",
    });
    crate::atomic::write_atomic(
        &dir.join("spec.json"),
        crate::output::render(&spec).as_bytes(),
    )?;
    let mut runs: Vec<(&'static str, u64, ModelFreeRun)> = Vec::new();
    let mut csv = String::from("method,seed,iter,samples,normalized_error\n");
    for &seed in &seeds {
        for method in ["ipo", "rpg"] {
            let (settings, iterations) = if method == "ipo" {
                (&ipo, ipo.default_iterations())
            } else {
                (&rpg, rpg_iters)
            };
            if !args.quiet {
                eprintln!("model-free {method}, seed {seed} ...");
            }
            let run_settings = RunSettings {
                seed,
                max_iterations: iterations,
                ..settings.default_run()
            };
            let (run, _) = learn_on_problem(
                &problem,
                settings,
                None,
                &run_settings,
                &mut lqc::run::Silent,
            )
            .map_err(|e| CliError::failure(format!("model-free {method} seed {seed}: {e}")))?;
            for r in &run.history {
                let _ = writeln!(
                    csv,
                    "{method},{seed},{},{},{:e}",
                    r.iter,
                    r.samples.unwrap_or(0),
                    r.normalized_error
                );
            }
            runs.push((method, seed, run));
            if crate::progress::interrupted() {
                break;
            }
        }
        if crate::progress::interrupted() {
            break;
        }
    }
    let interrupted = crate::progress::interrupted();
    crate::atomic::write_atomic(&dir.join("model_free.csv"), csv.as_bytes())?;
    // Median and spread per method, per iteration (sample counts are the same for every seed).
    let mut series = Vec::new();
    let mut summary = String::new();
    let _ = writeln!(
        summary,
        "# Model-free learning: `lqc experiment model-free{}`\n",
        if args.quick { " --quick" } else { "" }
    );
    let _ = writeln!(summary, "Problem: paper setup, n = {n}, k = {k} (seed {pseed}), tau = {:.4}; {} seeds; wall time {:.1} s. Settings: `spec.json`; data: `model_free.csv`.\n", problem.tau(), seeds.len(), start.elapsed().as_secs_f64());
    let _ = writeln!(summary, "| method | samples | median final error | min | max | target | verdict |\n|---|---|---|---|---|---|---|");
    for (method, target) in [("ipo", 1e-3), ("rpg", 5e-2)] {
        let these: Vec<&ModelFreeRun> = runs
            .iter()
            .filter(|r| r.0 == method)
            .map(|r| &r.2)
            .collect();
        let len = these.iter().map(|r| r.history.len()).min().unwrap_or(0);
        if len == 0 {
            let _ = writeln!(summary, "| {method} | - | not run (interrupted) | | | | |");
            continue;
        }
        let (mut med, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new());
        for t in 0..len {
            // log10 of the samples (both methods span two orders of magnitude); 1 at the start.
            let x = (these[0].history[t].samples.unwrap_or(0).max(1) as f64).log10();
            let mut e: Vec<f64> = these
                .iter()
                .map(|r| r.history[t].normalized_error)
                .collect();
            let m = median(&mut e);
            med.push((x, m));
            lo.push((x, e[0]));
            hi.push((x, e[e.len() - 1]));
        }
        let label = if method == "ipo" {
            "IPO (LSTD-Q)"
        } else {
            "RPG (Algorithm 1)"
        };
        let (fm, fl, fh) = (med[len - 1].1, lo[len - 1].1, hi[len - 1].1);
        // The plot's x is log10(samples); the table gives the samples themselves.
        let samples = these[0].history[len - 1].samples.unwrap_or(0) as f64;
        let _ = writeln!(
            summary,
            "| {label} | {samples:.2e} | {fm:.2e} | {fl:.2e} | {fh:.2e} | {target:.0e} | {} |",
            if fm <= target { "met" } else { "not met" }
        );
        series.push(Series {
            label: format!("{label}: median"),
            points: med,
        });
        series.push(Series {
            label: format!("{label}: min over seeds"),
            points: lo,
        });
        series.push(Series {
            label: format!("{label}: max over seeds"),
            points: hi,
        });
    }
    if interrupted {
        let _ = writeln!(
            summary,
            "\n**Interrupted** (a stop signal) after {} of {} runs; the table and the plot hold the runs that ran, the last of them possibly cut short.",
            runs.len(),
            2 * seeds.len()
        );
    }
    plot(
        dir,
        "model_free",
        &format!(
            "Model-free learning (n = {n}, k = {k}), {} seeds",
            seeds.len()
        ),
        "log10 of samples (state-steps simulated)",
        &series,
    )?;
    crate::atomic::write_atomic(&dir.join("summary.md"), summary.as_bytes())?;
    eprintln!(
        "lqc experiment model-free: wrote {} ({:.1} s)",
        dir.display(),
        start.elapsed().as_secs_f64()
    );
    if interrupted {
        // As `experiment paper`: the files are complete for what ran; exit 1 says the
        // experiment is not.
        return Err(CliError::failure(format!(
            "interrupted; partial results are in {}",
            dir.display()
        )));
    }
    Ok(())
}
