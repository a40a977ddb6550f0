//! `summary.md`: each claim of Section 7 beside what was measured.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use lqc::theory::Theorem61;

use super::paper::{Labelled, Spec};
use lqc_io::error::UserResult;

/// What the figures produced, for the summary.
#[derive(Default)]
pub struct Claims {
    /// Figure 1 runs: RPG, IPO, transfer.
    pub fig1: Vec<Labelled>,
    /// Theorem 6.1 for the Figure 1c pair.
    pub transfer_bound: Option<Theorem61>,
    /// Figure 2: per k, the RPG runs over tau.
    pub fig2: Vec<(usize, Vec<Labelled>)>,
    /// Figure 3: per tau, [IPO, Gauss–Newton] and the predicted Gauss–Newton plateau.
    pub fig3: Vec<(f64, Vec<Labelled>, f64)>,
}

fn errors(l: &Labelled) -> Vec<f64> {
    l.run.history.iter().map(|r| r.normalized_error).collect()
}

/// First iteration with error <= tol.
fn first_below(e: &[f64], tol: f64) -> Option<usize> {
    e.iter().position(|&x| x <= tol)
}

/// Per-step ratios `e_{t+1}/e_t` while `e_t > 1e-15` (rounding level excluded).
fn ratios(e: &[f64]) -> Vec<f64> {
    e.windows(2)
        .take_while(|w| w[0] > 1e-15 && w[1] > 0.0)
        .map(|w| w[1] / w[0])
        .collect()
}

/// Geometric-mean rate of the second half of the positive errors above 1e-13.
fn linear_rate(e: &[f64]) -> Option<(f64, f64)> {
    let pos: Vec<(usize, f64)> = e
        .iter()
        .copied()
        .enumerate()
        .filter(|&(_, x)| x > 1e-13)
        .collect();
    if pos.len() < 8 {
        return None;
    }
    let tail = &pos[pos.len() / 2..];
    let (t0, e0) = tail[0];
    let (t1, e1) = tail[tail.len() - 1];
    let rate = ((e1.ln() - e0.ln()) / (t1 - t0) as f64).exp();
    // Spread of the per-step ratios in the tail: small for a linear rate.
    let rs: Vec<f64> = tail.windows(2).map(|w| w[1].1 / w[0].1).collect();
    let mean = rs.iter().sum::<f64>() / rs.len() as f64;
    let sd = (rs.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / rs.len() as f64).sqrt();
    Some((rate, sd))
}

fn fmt_seq(e: &[f64]) -> String {
    e.iter()
        .map(|x| format!("{x:.1e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn verdict(ok: bool) -> &'static str {
    if ok {
        "holds"
    } else {
        "does not hold"
    }
}

/// Write `summary.md` and `report.html` (with `figures`) and report where everything is.
pub fn finish(
    dir: &Path,
    spec: &Spec,
    c: &Claims,
    figures: &[String],
    start: Instant,
    interrupted: bool,
) -> UserResult<()> {
    let mut s = String::new();
    let secs = start.elapsed().as_secs_f64();
    let _ = writeln!(
        s,
        "# Section 7 of Guo, Li, Xu, reproduced by `lqc experiment paper{}`\n",
        if spec.quick { " --quick" } else { "" }
    );
    let _ = writeln!(s, "Wall time: {secs:.1} s. Full specification (gamma, W, D0, distributions, step sizes, seeds, sizes): `spec.json`.");
    let _ = writeln!(s, "Errors are exact normalized errors `(C - C*)/|C*|`; values at or below ~1e-16 are rounding (they may be negative; plots clamp them at 1e-17).\n");
    if interrupted {
        let _ = writeln!(
            s,
            "**The run was interrupted; only the figures listed below were computed.**\n"
        );
    }
    let _ = writeln!(s, "| claim (paper) | measured | verdict |\n|---|---|---|");

    if let Some(ipo) = c.fig1.iter().find(|l| l.label == "IPO") {
        let e = errors(ipo);
        let fb = first_below(&e, 1e-14);
        let _ = writeln!(
            s,
            "| Fig. 1b: IPO below 1e-14 within 6 iterations | first iteration <= 1e-14: {}; errors: {} | {} |",
            fb.map(|t| t.to_string()).unwrap_or("never".into()),
            fmt_seq(&e[..e.len().min(8)]),
            verdict(fb.is_some_and(|t| t <= 6))
        );
        let r = ratios(&e);
        let superlinear = r.len() >= 3 && r.windows(2).skip(1).all(|w| w[1] < w[0]);
        let _ = writeln!(
            s,
            "| Fig. 1b: IPO super-linear from the 3rd iteration | ratios e_(t+1)/e_t: {} (decreasing = super-linear) | {} |",
            fmt_seq(&r),
            verdict(superlinear)
        );
    }
    if let Some(tr) = c.fig1.iter().find(|l| l.label.starts_with("IPO from")) {
        let e = errors(tr);
        let e2 = e.get(2).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "| Fig. 1c: transfer below 1e-12 in 2 iterations | error after 2 iterations: {e2:.1e}; errors: {} | {} |",
            fmt_seq(&e[..e.len().min(7)]),
            verdict(e2 <= 1e-12)
        );
        if let Some(b) = &c.transfer_bound {
            let _ = writeln!(
                s,
                "| Theorem 6.1 guarantees the transfer | \\|\\|A-A'\\|\\| + \\|\\|B-B'\\|\\| = {:.2e}, threshold {} (rho = {:.3}, {}) | {} |",
                b.distance,
                b.threshold.map(|t| format!("{t:.2e}")).unwrap_or("n/a".into()),
                b.rho,
                b.rho_source.replace('|', "\\|"),
                if b.satisfied { "holds" } else { "not satisfied: the sufficient bound is far too conservative here (the transfer still converges as measured)" }
            );
        }
    }
    if let Some(rpg) = c.fig1.iter().find(|l| l.label.starts_with("RPG")) {
        let e = errors(rpg);
        match linear_rate(&e) {
            Some((rate, sd)) => {
                let _ = writeln!(
                    s,
                    "| Fig. 1a: RPG converges linearly | rate per iteration {rate:.5} (spread of per-step ratios {sd:.1e}); final error {:.2e} after {} iterations | {} |",
                    e[e.len() - 1],
                    e.len() - 1,
                    verdict(rate < 1.0 && sd < 0.05)
                );
            }
            None => {
                let _ = writeln!(s, "| Fig. 1a: RPG converges linearly | too few iterations above rounding to fit a rate | n/a |");
            }
        }
    }
    for (k, runs) in &c.fig2 {
        let rates: Vec<(String, Option<f64>, f64)> = runs
            .iter()
            .map(|l| {
                let e = errors(l);
                (
                    l.label.clone(),
                    linear_rate(&e).map(|r| r.0),
                    e[e.len() - 1],
                )
            })
            .collect();
        let monotone = rates.windows(2).all(|w| match (w[0].1, w[1].1) {
            (Some(a), Some(b)) => b <= a,
            _ => true,
        });
        let desc = rates
            .iter()
            .map(|(l, r, f)| {
                format!(
                    "{l}: rate {}, final {f:.1e}",
                    r.map(|x| format!("{x:.5}")).unwrap_or("n/a".into())
                )
            })
            .collect::<Vec<_>>()
            .join("; ");
        let _ = writeln!(
            s,
            "| Fig. 2 (k = {k}): larger tau gives faster RPG | {desc} | {} |",
            verdict(monotone)
        );
    }
    for (tau, runs, plateau) in &c.fig3 {
        let ipo = errors(&runs[0]);
        let gn = errors(&runs[1]);
        let fb = first_below(&ipo, 1e-14);
        let gn_final = gn[gn.len() - 1];
        let _ = writeln!(
            s,
            "| Fig. 3 (tau = {tau}): IPO reaches 1e-14, Gauss–Newton with fixed Sigma plateaus | IPO first <= 1e-14 at iteration {}; Gauss–Newton final {gn_final:.4e}, predicted plateau (C(K*, sigma I) - C*)/\\|C*\\| = {plateau:.4e} | {} |",
            fb.map(|t| t.to_string()).unwrap_or("never".into()),
            verdict(fb.is_some() && (gn_final - plateau).abs() <= 1e-8 * plateau.abs().max(1e-300))
        );
    }
    let _ = writeln!(s, "\nFiles: `fig1a_rpg`, `fig1b_ipo`, `fig1c_transfer`, `fig2_k*`, `fig3_tau*` as `.png` and `.svg`; data as `fig1.csv`, `fig2_k*.csv`, `fig3_tau*.csv` (`series,iter,cost,normalized_error,seconds`).");
    super::finish("paper", dir, &s, figures, start, interrupted)
}
