//! `lqc experiment model-free`: normalized error against samples for model-free IPO
//! (LSTD-Q), RPG with Algorithm 1's zeroth-order gradients and RPG from a learned critic,
//! over several seeds: median and spread, and the samples each needs to reach 1e-1, 1e-2,
//! 1e-3.

use std::fmt::Write as _;
use std::time::Instant;

use lqc::settings::{Gradient, ModelFreeRpgSettings, ZerothOrderSettings};
use lqc::{random_problem, Algorithm, Job, RandomSpec, Run as ModelFreeRun, RunSettings, Source};
use serde_json::json;

use super::Options;
use crate::plot::{plot_bands, Band};
use crate::Watch;
use lqc_io::error::{UserError, UserResult};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Run the experiment.
pub fn run(args: &Options, watch: Watch<'_>) -> UserResult<()> {
    let start = Instant::now();
    let dir = &args.output;
    lqc_io::atomic::check_folder(dir, "--output")?;
    let (n, k, pseed) = (4usize, 2usize, 7u64);
    let seeds: Vec<u64> = (0..if args.quick { 2 } else { 5 }).collect();
    // RPG as `lqc model-free` defaults: 1000 perturbations, 500 updates, decay after 200.
    // RPG and IPO with the library's defaults (`lqc model-free`); --quick shortens RPG to
    // 60 updates of 60 perturbations, with the decay after 2/5 of them as the defaults do.
    let defaults = ZerothOrderSettings::default();
    let (rpg_iters, rpg_m) = if args.quick {
        (60, 60)
    } else {
        (lqc::settings::MODEL_FREE_RPG_ITERATIONS, defaults.rollouts)
    };
    let rpg = Algorithm::ModelFreeRpg(ModelFreeRpgSettings {
        gradient: Gradient::ZerothOrder(ZerothOrderSettings {
            rollouts: rpg_m,
            decay_after: Some(rpg_iters * 2 / 5),
            ..defaults
        }),
        ..ModelFreeRpgSettings::default()
    });
    let ipo = Algorithm::ModelFreeIpo(Default::default());
    // RPG from the critic, with the library's defaults (fast enough for --quick too).
    let critic = Algorithm::ModelFreeRpg(ModelFreeRpgSettings::critic());
    let problem = random_problem(&RandomSpec::new(n, k, pseed))
        .map_err(|e| UserError::failure(e.to_string()))?;
    let horizon = lqc::model_free::default_horizon(problem.gamma());
    let spec = json!({
        "problem": {"generator": "lqc generate (paper setup, see README)", "n": n, "k": k, "seed": pseed, "gamma": problem.gamma(), "tau": problem.tau()},
        "seeds": seeds, "horizon": horizon,
        "rpg": {"settings": rpg, "iterations": rpg_iters, "steps": "Lemma 4.3 with estimated H_K"},
        "ipo": {"settings": ipo, "iterations": ipo.default_iterations(), "estimator": "LSTD-Q"},
        "rpg-critic": {"settings": critic, "iterations": critic.default_iterations(), "estimator": "LSTD-Q critic over every transition so far; Lemma 4.3 steps from its H_K"},
        "rng": format!("run seed s: {}", lqc::model_free::seeds::description()),
        "reporting": "exact normalized error (C - C*)/|C*| of each iterate; the learners see only the simulator",
    });
    lqc_io::atomic::write_atomic(
        &dir.join("spec.json"),
        lqc_io::output::render(&spec).as_bytes(),
    )?;
    let methods = [
        ("ipo", &ipo, ipo.default_iterations()),
        ("rpg", &rpg, rpg_iters),
        ("rpg-critic", &critic, critic.default_iterations()),
    ];
    let mut runs: Vec<(&'static str, u64, ModelFreeRun)> = Vec::new();
    let mut csv = String::from("method,seed,iter,samples,normalized_error\n");
    for &seed in &seeds {
        for &(method, settings, iterations) in &methods {
            if watch.reporter.notes() {
                eprintln!("model-free {method}, seed {seed} ...");
            }
            let job = Job {
                run: RunSettings {
                    seed,
                    max_iterations: iterations,
                    cancel: watch.cancel.clone(),
                    ..settings.default_run()
                },
                ..Job::new(settings.clone())
            };
            let run = lqc::learn(Source::Problem(&problem), &job, &mut lqc::Silent)
                .map_err(|e| UserError::failure(format!("model-free {method} seed {seed}: {e}")))?
                .run;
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
            if watch.cancelled() {
                break;
            }
        }
        if watch.cancelled() {
            break;
        }
    }
    let interrupted = watch.cancelled();
    lqc_io::atomic::write_atomic(&dir.join("model_free.csv"), csv.as_bytes())?;
    // Median and spread per method, per iteration (sample counts are the same for every
    // seed); the table: the samples at which the median first reaches 1e-1, 1e-2, 1e-3.
    let mut bands = Vec::new();
    let mut summary = String::new();
    let _ = writeln!(
        summary,
        "# Model-free learning: `lqc experiment model-free{}`\n",
        if args.quick { " --quick" } else { "" }
    );
    let _ = writeln!(summary, "Problem: paper setup, n = {n}, k = {k} (seed {pseed}), tau = {:.4}; {} seeds; wall time {:.1} s. Settings: `spec.json`; data: `model_free.csv`; plot: `model_free.png` (median line, min–max band over seeds, log axes from the first batch).\n", problem.tau(), seeds.len(), start.elapsed().as_secs_f64());
    let _ = writeln!(summary, "| method | samples | median final error | min | max | target | verdict | samples to 1e-1 | to 1e-2 | to 1e-3 |\n|---|---|---|---|---|---|---|---|---|---|");
    let mut to_1e2 = std::collections::BTreeMap::new();
    for (method, label, target) in [
        ("ipo", "IPO (LSTD-Q)", 1e-3),
        ("rpg", "RPG (Algorithm 1, zeroth-order)", 5e-2),
        ("rpg-critic", "RPG (critic)", 1e-3),
    ] {
        let these: Vec<&ModelFreeRun> = runs
            .iter()
            .filter(|r| r.0 == method)
            .map(|r| &r.2)
            .collect();
        let len = these.iter().map(|r| r.history.len()).min().unwrap_or(0);
        if len < 2 {
            let _ = writeln!(
                summary,
                "| {label} | - | not run (interrupted) | | | | | | | |"
            );
            continue;
        }
        let mut points = Vec::new();
        for t in 1..len {
            let x = these[0].history[t].samples.unwrap_or(0).max(1) as f64;
            let mut e: Vec<f64> = these
                .iter()
                .map(|r| r.history[t].normalized_error)
                .collect();
            let m = median(&mut e);
            points.push((x, m, e[0], e[e.len() - 1]));
        }
        let reach = |level: f64| points.iter().find(|p| p.1 <= level).map(|p| p.0);
        let show = |v: Option<f64>| v.map_or("not reached".to_string(), |x| format!("{x:.2e}"));
        to_1e2.insert(method, reach(1e-2));
        let &(samples, fm, fl, fh) = points.last().expect("len >= 2");
        let _ = writeln!(
            summary,
            "| {label} | {samples:.2e} | {fm:.2e} | {fl:.2e} | {fh:.2e} | {target:.0e} | {} | {} | {} | {} |",
            if fm <= target { "met" } else { "not met" },
            show(reach(1e-1)),
            show(reach(1e-2)),
            show(reach(1e-3)),
        );
        bands.push(Band {
            label: format!("{label}: median, min–max"),
            points,
        });
    }
    if let (Some(Some(c)), Some(Some(i))) = (to_1e2.get("rpg-critic"), to_1e2.get("ipo")) {
        let _ = writeln!(
            summary,
            "\nRPG from the critic reaches 1e-2 with {:.1}x the samples IPO needs (target: at most 10x).",
            c / i
        );
    }
    if interrupted {
        let _ = writeln!(
            summary,
            "\n**Interrupted** (a stop signal) after {} of {} runs; the table and the plot hold the runs that ran, the last of them possibly cut short.",
            runs.len(),
            methods.len() * seeds.len()
        );
    }
    plot_bands(
        dir,
        "model_free",
        &format!(
            "Model-free learning (n = {n}, k = {k}), {} seeds",
            seeds.len()
        ),
        "samples (state-steps simulated)",
        &bands,
    )?;
    super::finish("model-free", dir, &summary, start, interrupted)
}
