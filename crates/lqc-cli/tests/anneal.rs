//! `lqc train --anneal` and `lqc model-free --anneal` from `K0 = 0` on an unstable system,
//! the hint without `--anneal`, and the typed error of a system that is not stabilizable.

mod common;

use common::{fails, lqc};
use serde_json::Value;
use tempfile::TempDir;

/// `rho(sqrt(0.9) A) = sqrt(0.9) * 1.6 = 1.52`: K0 = 0 is not stabilizing.
const UNSTABLE: &str = r#"
gamma = 0.9
tau = 0.5
A = [[1.6, 0.3, 0.0], [0.0, 1.1, 0.2], [0.1, 0.0, 0.7]]
B = [[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]]
Q = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
R = [[1.0, 0.0], [0.0, 1.0]]
W = [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]]
"#;

/// The first state grows by 2 a step and no action reaches it.
const NOT_STABILIZABLE: &str = r#"{"gamma": 0.9, "tau": 1.0, "A": [[2.0, 0.0], [0.0, 0.5]],
  "B": [[0.0], [1.0]], "Q": [[1.0, 0.0], [0.0, 1.0]], "R": [[1.0]]}"#;

const ZERO: &str =
    r#"{"K": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], "Sigma": [[1.0, 0.0], [0.0, 1.0]]}"#;

fn files(dir: &TempDir) -> (String, String, String) {
    let path = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    (
        path("unstable.toml", UNSTABLE),
        path("zero.json", ZERO),
        path("nostab.json", NOT_STABILIZABLE),
    )
}

fn json(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn train_with_anneal_finds_the_optimum_from_zero_and_records_the_stages() {
    let dir = TempDir::new().unwrap();
    let (unstable, zero, _) = files(&dir);
    let out = dir.path().join("run.json");
    let csv = dir.path().join("run.csv");
    lqc()
        .args([
            "train",
            "--problem",
            &unstable,
            "--algorithm",
            "ipo",
            "--policy",
            &zero,
        ])
        .args(["--anneal", "--iterations", "20", "--quiet", "--output"])
        .arg(&out)
        .arg("--csv")
        .arg(&csv)
        .assert()
        .success();
    let v = json(&out);
    let stages = v["stages"].as_array().unwrap();
    assert!(stages.len() >= 2, "{stages:?}");
    assert_eq!(stages.last().unwrap()["gamma"], 0.9);
    for s in stages {
        assert!(s["spectral_radius_at_end"].as_f64().unwrap() < 1.0);
    }
    let iters = v["iterations"].as_array().unwrap();
    let last = iters.last().unwrap();
    assert!(last["normalized_error"].as_f64().unwrap().abs() <= 1e-12);
    assert_eq!(last["stage"], stages.len() - 1);
    assert_eq!(v["settings"]["anneal"]["margin"], 0.9);
    assert!(std::fs::read_to_string(&csv).unwrap().lines().count() == iters.len() + 1);
}

#[test]
fn without_anneal_a_non_stabilizing_start_says_use_anneal() {
    let dir = TempDir::new().unwrap();
    let (unstable, zero, _) = files(&dir);
    fails(
        &[
            "train",
            "--problem",
            &unstable,
            "--algorithm",
            "ipo",
            "--policy",
            &zero,
            "--quiet",
        ],
        &["not stabilizing", "use --anneal"],
    );
}

#[test]
fn a_system_that_is_not_stabilizable_ends_with_the_typed_error() {
    let dir = TempDir::new().unwrap();
    let (_, _, nostab) = files(&dir);
    for command in ["train", "model-free"] {
        fails(
            &[
                command,
                "--problem",
                &nostab,
                "--algorithm",
                "ipo",
                "--anneal",
                "--quiet",
            ],
            &["not stabilizable"],
        );
    }
}

#[test]
fn model_free_with_anneal_learns_the_unstable_system() {
    let dir = TempDir::new().unwrap();
    let (unstable, zero, _) = files(&dir);
    let out = dir.path().join("mf.json");
    lqc()
        .args([
            "model-free",
            "--problem",
            &unstable,
            "--algorithm",
            "ipo",
            "--policy",
            &zero,
        ])
        .args(["--anneal", "--seed", "1", "--quiet", "--output"])
        .arg(&out)
        .assert()
        .success();
    let v = json(&out);
    assert!(v["stages"].as_array().unwrap().len() >= 2);
    let e = v["iterations"].as_array().unwrap().last().unwrap()["normalized_error"]
        .as_f64()
        .unwrap();
    assert!((0.0..=1e-2).contains(&e), "error {e}");
}

#[test]
fn the_quick_anneal_experiment_writes_its_table_plot_and_data() {
    let dir = TempDir::new().unwrap();
    let out = dir.path().join("anneal");
    lqc()
        .args(["experiment", "anneal", "--quick", "--quiet", "--output"])
        .arg(&out)
        .assert()
        .success();
    for f in [
        "summary.md",
        "anneal.csv",
        "anneal.png",
        "anneal.svg",
        "spec.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("| 20 | 5 | 5 |"), "{summary}");
    assert!(summary.contains("Model-free: n = 4"), "{summary}");
}
