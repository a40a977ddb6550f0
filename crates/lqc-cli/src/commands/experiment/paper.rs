//! Figures 1–3 of Section 7. The paper fixes `K0 = 0.01`, `Sigma0 = I`,
//! `tau = sigma_min(R)` (Figure 1), the sizes, and the transfer perturbation
//! `U[0, 1e-3]`; it leaves open gamma, W, D0, the distributions, the RPG step sizes
//! and the iteration counts. Our choices are in [`Spec`] and written to `spec.json`.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use lqc::theory::RhoChoice;
use lqc::{
    evaluate_value, perturb, random_problem, solve_optimal, transfer, GaussNewton, GaussianPolicy,
    Ipo, Lqc, Perturbation, RandomSpec, Rpg, Run, Settings, StepRule, Stop, Update,
};
use serde_json::{json, Value};

use super::summary::{self, Claims};
use super::PaperArgs;
use crate::error::{CliError, CliResult};
use crate::plot::{plot, Series};
use crate::progress::Progress;

/// The experiment's full specification.
#[derive(Clone, Debug)]
pub struct Spec {
    pub quick: bool,
    pub gamma: f64,
    pub noise: f64,
    pub a_scale: f64,
    pub fig1: (usize, usize, u64),
    pub fig1_rpg_iterations: usize,
    pub ipo_iterations: usize,
    pub transfer_iterations: usize,
    pub transfer_seed: u64,
    pub fig2_n: usize,
    pub fig2_ks: Vec<usize>,
    pub fig2_seed: u64,
    pub fig2_taus: Vec<f64>,
    pub fig2_rpg_iterations: usize,
    pub fig3: (usize, usize, u64),
    pub fig3_taus: Vec<f64>,
    pub gn_sigma: f64,
}

impl Spec {
    fn new(quick: bool) -> Self {
        Self {
            quick,
            gamma: 0.9,
            noise: 0.01,
            a_scale: 0.9,
            fig1: if quick { (40, 20, 1) } else { (400, 200, 1) },
            fig1_rpg_iterations: if quick { 300 } else { 600 },
            ipo_iterations: 10,
            transfer_iterations: 6,
            transfer_seed: 2,
            fig2_n: if quick { 30 } else { 200 },
            fig2_ks: if quick { vec![3, 10] } else { vec![10, 50] },
            fig2_seed: 3,
            fig2_taus: vec![0.1, 0.5, 1.0, 2.0],
            fig2_rpg_iterations: if quick { 300 } else { 1000 },
            fig3: if quick { (30, 10, 4) } else { (200, 50, 4) },
            fig3_taus: vec![0.01, 0.5],
            gn_sigma: 1.0,
        }
    }

    fn json(&self) -> Value {
        json!({
            "quick": self.quick,
            "common": {
                "gamma": self.gamma,
                "W": format!("{} I", self.noise),
                "D0": "I",
                "A": format!("G / sigma_max(G) * {} / sqrt(gamma), G_ij ~ N(0,1)", self.a_scale),
                "B": "B_ij ~ N(0, 1/n)",
                "Q": "G^T G / n, G_ij ~ N(0,1)",
                "R": "I + G^T G / k, G_ij ~ N(0,1)",
                "rng": "ChaCha8, seed_from_u64(seed), draws in the order A, B, Q, R (lqc generate)",
                "initial_policy": "K0 = 0.01 in every entry, Sigma0 = I (as in the paper)",
                "normalized_error": "(C - C*)/|C*|, C* from Theorem 2.1 (Riccati solution refined by Newton)",
                "evaluation": "exact (Stein equations), no sampling",
            },
            "figure1": {
                "n": self.fig1.0, "k": self.fig1.1, "seed": self.fig1.2, "tau": "sigma_min(R)",
                "a_rpg": {"step": "Lemma 4.3 rule recomputed every iteration: eta1 = 1/(2||H_K||), a = 0.99 min{tau/(2||H_K||), sigma_min(Sigma)}, eta2 = 2(1-gamma)a^2/tau", "iterations": self.fig1_rpg_iterations},
                "b_ipo": {"iterations": self.ipo_iterations},
                "c_transfer": {"perturbation": "A_bar = A + U[0,1e-3], B_bar = B + U[0,1e-3] entrywise", "seed": self.transfer_seed, "iterations": self.transfer_iterations, "start": "(K*, Sigma*) of (A, B)"},
            },
            "figure2": {
                "n": self.fig2_n, "k": self.fig2_ks, "seed": self.fig2_seed, "tau": self.fig2_taus,
                "rpg_step": "Lemma 4.3 rule (as Figure 1a)", "iterations": self.fig2_rpg_iterations,
                "note": "one problem per k; tau changes only the cost, not A, B, Q, R",
            },
            "figure3": {
                "n": self.fig3.0, "k": self.fig3.1, "seed": self.fig3.2, "tau": self.fig3_taus,
                "gauss_newton_sigma": self.gn_sigma, "iterations": self.ipo_iterations,
            },
        })
    }
}

fn problem(spec: &Spec, n: usize, k: usize, seed: u64, tau: Option<f64>) -> CliResult<Lqc> {
    let rs = RandomSpec {
        gamma: spec.gamma,
        tau,
        noise: spec.noise,
        a_scale: spec.a_scale,
        ..RandomSpec::new(n, k, seed)
    };
    random_problem(&rs)
        .map_err(|e| CliError::failure(format!("experiment: problem n={n} k={k}: {e}")))
}

/// One finished run with its label.
pub struct Labelled {
    pub label: String,
    pub run: Run,
}

fn settings(iterations: usize) -> Settings {
    Settings {
        record_gradients: false,
        ..Settings::with_iterations(iterations)
    }
}

fn train(
    p: &Lqc,
    update: &mut dyn Update,
    iterations: usize,
    label: &str,
    quiet: bool,
) -> CliResult<Labelled> {
    let opt =
        solve_optimal(p).map_err(|e| CliError::failure(format!("experiment {label}: {e}")))?;
    let mut progress = Progress::new(label, iterations, quiet);
    let r = lqc::run(
        p,
        update,
        GaussianPolicy::paper_initial(p),
        opt.cost,
        &settings(iterations),
        &mut progress,
    );
    progress.finish();
    let r = r.map_err(|e| CliError::failure(format!("experiment {label}: {e}")))?;
    Ok(Labelled {
        label: label.to_string(),
        run: r,
    })
}

fn series(runs: &[Labelled]) -> Vec<Series> {
    runs.iter()
        .map(|l| Series {
            label: l.label.clone(),
            points: l
                .run
                .history
                .iter()
                .map(|r| (r.iter as f64, r.normalized_error))
                .collect(),
        })
        .collect()
}

fn write_csv(dir: &Path, stem: &str, runs: &[Labelled]) -> CliResult<()> {
    let mut s = String::from("series,iter,cost,normalized_error,seconds\n");
    for l in runs {
        for r in &l.run.history {
            let _ = writeln!(
                s,
                "{},{},{:e},{:e},{:.6}",
                l.label, r.iter, r.cost, r.normalized_error, r.seconds
            );
        }
    }
    let path = dir.join(format!("{stem}.csv"));
    crate::atomic::write_atomic(&path, s.as_bytes())
}

fn interrupted(runs: &[Labelled]) -> bool {
    runs.iter().any(|l| l.run.stop == Stop::Interrupted)
}

fn lemma() -> CliResult<Rpg> {
    Rpg::new(StepRule::Lemma).map_err(|e| CliError::failure(e.to_string()))
}

/// Run all figures; each is written as soon as it is done.
pub fn run(args: &PaperArgs) -> CliResult<()> {
    let spec = Spec::new(args.quick);
    let dir = &args.output;
    crate::atomic::check_folder(dir, "--output")?;
    let spec_path = dir.join("spec.json");
    crate::atomic::write_atomic(&spec_path, crate::output::render(&spec.json()).as_bytes())?;
    let start = Instant::now();
    let mut claims = Claims::default();
    let q = args.quiet;

    // Figure 1: n=400, k=200, tau = sigma_min(R).
    let (n, k, seed) = spec.fig1;
    let p1 = problem(&spec, n, k, seed, None)?;
    let a = vec![train(
        &p1,
        &mut lemma()?,
        spec.fig1_rpg_iterations,
        "RPG (Lemma 4.3 steps)",
        q,
    )?];
    let b = vec![train(&p1, &mut Ipo, spec.ipo_iterations, "IPO", q)?];
    let target = perturb(
        &p1,
        Perturbation::Uniform {
            low: 0.0,
            high: 1e-3,
        },
        spec.transfer_seed,
    )
    .map_err(|e| CliError::failure(format!("experiment: perturbation: {e}")))?;
    let mut progress = Progress::new("transfer", spec.transfer_iterations, q);
    let tr = transfer(
        &p1,
        &target,
        &settings(spec.transfer_iterations),
        &mut progress,
        RhoChoice::Best,
    )
    .map_err(|e| CliError::failure(format!("experiment transfer: {e}")))?;
    progress.finish();
    claims.transfer_bound = Some(tr.bound.clone());
    let c = vec![Labelled {
        label: "IPO from the source optimum".into(),
        run: tr.run,
    }];
    let title = |s: &str| {
        format!(
            "{s} (n = {n}, k = {k}, tau = sigma_min(R) = {:.3})",
            p1.tau()
        )
    };
    plot(
        dir,
        "fig1a_rpg",
        &title("Fig. 1a: RPG"),
        "iteration",
        &series(&a),
    )?;
    plot(
        dir,
        "fig1b_ipo",
        &title("Fig. 1b: IPO"),
        "iteration",
        &series(&b),
    )?;
    plot(
        dir,
        "fig1c_transfer",
        &title("Fig. 1c: transfer"),
        "iteration",
        &series(&c),
    )?;
    let fig1: Vec<Labelled> = a.into_iter().chain(b).chain(c).collect();
    write_csv(dir, "fig1", &fig1)?;
    claims.fig1 = fig1;
    if interrupted(&claims.fig1) {
        return summary::finish(dir, &spec, &claims, start, true);
    }

    // Figure 2: RPG for several tau; n=200, k in {10, 50}.
    for &k2 in &spec.fig2_ks {
        let mut runs = Vec::new();
        for &tau in &spec.fig2_taus {
            let p = problem(&spec, spec.fig2_n, k2, spec.fig2_seed, Some(tau))?;
            runs.push(train(
                &p,
                &mut lemma()?,
                spec.fig2_rpg_iterations,
                &format!("RPG tau = {tau}"),
                q,
            )?);
            if interrupted(&runs) {
                break;
            }
        }
        let stem = format!("fig2_k{k2}");
        plot(
            dir,
            &stem,
            &format!(
                "Fig. 2: RPG for several tau (n = {}, k = {k2})",
                spec.fig2_n
            ),
            "iteration",
            &series(&runs),
        )?;
        write_csv(dir, &stem, &runs)?;
        let stop = interrupted(&runs);
        claims.fig2.push((k2, runs));
        if stop {
            return summary::finish(dir, &spec, &claims, start, true);
        }
    }

    // Figure 3: IPO vs Gauss–Newton with Sigma = sigma I; n=200, k=50.
    let (n3, k3, seed3) = spec.fig3;
    for &tau in &spec.fig3_taus {
        let p = problem(&spec, n3, k3, seed3, Some(tau))?;
        let ipo = train(&p, &mut Ipo, spec.ipo_iterations, "IPO", q)?;
        let mut gn_update = GaussNewton::new(lqc::GaussNewtonSettings {
            sigma: spec.gn_sigma,
        })
        .map_err(|e| CliError::failure(e.to_string()))?;
        let gn = train(
            &p,
            &mut gn_update,
            spec.ipo_iterations,
            &format!("Gauss-Newton, Sigma = {} I", spec.gn_sigma),
            q,
        )?;
        // The plateau Gauss–Newton must reach: (C(K*, sigma I) - C*)/|C*|.
        let opt = solve_optimal(&p).map_err(|e| CliError::failure(e.to_string()))?;
        let pol = GaussianPolicy::new(
            opt.policy.K().to_owned(),
            faer::Mat::<f64>::identity(k3, k3) * faer::Scale(spec.gn_sigma),
        )
        .map_err(|e| CliError::failure(e.to_string()))?;
        let c_plateau = evaluate_value(&p, &pol)
            .map_err(|e| CliError::failure(e.to_string()))?
            .cost;
        let runs = vec![ipo, gn];
        let stem = format!("fig3_tau{tau}");
        plot(
            dir,
            &stem,
            &format!("Fig. 3: IPO vs Gauss-Newton (n = {n3}, k = {k3}, tau = {tau})"),
            "iteration",
            &series(&runs),
        )?;
        write_csv(dir, &stem, &runs)?;
        let stop = interrupted(&runs);
        claims
            .fig3
            .push((tau, runs, lqc::run::normalized_error(c_plateau, opt.cost)));
        if stop {
            return summary::finish(dir, &spec, &claims, start, true);
        }
    }
    summary::finish(dir, &spec, &claims, start, false)
}
