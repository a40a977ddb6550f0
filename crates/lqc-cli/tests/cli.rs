//! The `lqc` binary run as a user would: success paths and one test per class of bad input.
//! Every failure must exit with code 2 and print exactly one line on stderr that names the
//! file and what is wrong, never a panic or a backtrace.

use std::path::{Path, PathBuf};

mod common;

use common::{fails, lqc, succeeds, GOOD};
use serde_json::Value;
use tempfile::TempDir;

fn write(dir: &TempDir, name: &str, text: &str) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Run, expect exit 2 and a single stderr line containing every needle.
fn policy_fails(policy: &str, needles: &[&str]) {
    let dir = TempDir::new().unwrap();
    let p = write(&dir, "p.json", GOOD);
    let pol = write(&dir, "pol.json", policy);
    fails(
        &[
            "evaluate",
            "--problem",
            p.to_str().unwrap(),
            "--policy",
            pol.to_str().unwrap(),
        ],
        needles,
    );
}

fn solve_json(p: &Path) -> Value {
    let out = common::run_ok(["solve", "--problem", p.to_str().unwrap()]);
    serde_json::from_slice(&out.stdout).unwrap()
}

fn with_field(field: &str, value: &str) -> String {
    let mut v: Value = serde_json::from_str(GOOD).unwrap();
    v[field] = serde_json::from_str(value).unwrap();
    v.to_string()
}

fn write_npy(path: &Path, rows: usize, cols: usize, data_c_order: &[f64], fortran: bool) {
    use npyz::WriterBuilder;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let opts = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[rows as u64, cols as u64]);
    let opts = if fortran {
        opts.order(npyz::Order::Fortran)
    } else {
        opts
    };
    let mut w = opts.writer(&mut f).begin_nd().unwrap();
    if fortran {
        for j in 0..cols {
            for i in 0..rows {
                w.push(&data_c_order[i * cols + j]).unwrap();
            }
        }
    } else {
        for v in data_c_order {
            w.push(v).unwrap();
        }
    }
    w.finish().unwrap();
}

#[test]
fn solve_inline_json_has_the_documented_keys() {
    let dir = TempDir::new().unwrap();
    let p = write(&dir, "p.json", GOOD);
    let v = solve_json(&p);
    for key in [
        "K",
        "Sigma",
        "P",
        "q",
        "cost",
        "riccati_residual",
        "spectral_radius",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert!(v["riccati_residual"].as_f64().unwrap() <= 1e-12);
    assert!(v["spectral_radius"].as_f64().unwrap() < 1.0);
    assert_eq!(v["K"].as_array().unwrap().len(), 1);
    assert_eq!(v["K"][0].as_array().unwrap().len(), 2);
}

#[test]
fn toml_and_npy_in_both_orders_give_the_same_answer() {
    let dir = TempDir::new().unwrap();
    let reference = solve_json(&write(&dir, "p.json", GOOD));
    write_npy(
        &dir.path().join("A.npy"),
        2,
        2,
        &[0.5, 0.1, 0.0, 0.4],
        false,
    );
    write_npy(
        &dir.path().join("Af.npy"),
        2,
        2,
        &[0.5, 0.1, 0.0, 0.4],
        true,
    );
    for a in ["A.npy", "Af.npy"] {
        let toml = format!(
            "gamma = 0.9\ntau = 1.0\nA = \"{a}\"\nB = [[0.0], [1.0]]\nQ = [[1.0, 0.0], [0.0, 1.0]]\nR = [[1.0]]\nW = [[0.01, 0.0], [0.0, 0.01]]\n"
        );
        let v = solve_json(&write(&dir, "p.toml", &toml));
        assert_eq!(v["K"], reference["K"], "{a}");
        assert_eq!(v["cost"], reference["cost"], "{a}");
    }
}

#[test]
fn generate_solve_evaluate_round_trip() {
    let dir = TempDir::new().unwrap();
    let p = dir.path().join("gen.json");
    succeeds(&[
        "generate",
        "--n",
        "6",
        "--k",
        "3",
        "--seed",
        "4",
        "--output",
        p.to_str().unwrap(),
    ]);
    let sol_path = dir.path().join("sol.json");
    succeeds(&[
        "solve",
        "--problem",
        p.to_str().unwrap(),
        "--output",
        sol_path.to_str().unwrap(),
    ]);
    let sol: Value = serde_json::from_str(&std::fs::read_to_string(&sol_path).unwrap()).unwrap();
    // The solution file is a valid policy file: evaluating it gives C* and zero gradients.
    let pol = write(
        &dir,
        "pol.json",
        &serde_json::json!({"K": sol["K"], "Sigma": sol["Sigma"]}).to_string(),
    );
    let out = lqc()
        .args([
            "evaluate",
            "--problem",
            p.to_str().unwrap(),
            "--policy",
            pol.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let ev: Value = serde_json::from_slice(&out.stdout).unwrap();
    let (c, cs) = (ev["cost"].as_f64().unwrap(), sol["cost"].as_f64().unwrap());
    assert!((c - cs).abs() < 1e-12 * cs.abs().max(1.0), "{c} vs {cs}");
    for key in [
        "cost",
        "P",
        "q",
        "S",
        "grad_K",
        "grad_Sigma",
        "spectral_radius",
    ] {
        assert!(ev.get(key).is_some(), "missing {key}");
    }
    let gk: f64 = ev["grad_K"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap())
        .map(|x| x.as_f64().unwrap().abs())
        .fold(0.0, f64::max);
    assert!(gk < 1e-9, "grad_K at the optimum: {gk}");
    // Same seed, same file.
    let p2 = dir.path().join("gen2.json");
    succeeds(&[
        "generate",
        "--n",
        "6",
        "--k",
        "3",
        "--seed",
        "4",
        "--output",
        p2.to_str().unwrap(),
    ]);
    assert_eq!(std::fs::read(&p).unwrap(), std::fs::read(&p2).unwrap());
    // --npy writes matrices beside the file and they solve the same.
    let p3 = dir.path().join("gen3.json");
    succeeds(&[
        "generate",
        "--n",
        "6",
        "--k",
        "3",
        "--seed",
        "4",
        "--npy",
        "--output",
        p3.to_str().unwrap(),
    ]);
    assert!(dir.path().join("gen3_A.npy").exists());
    assert_eq!(solve_json(&p3)["cost"], sol["cost"]);
}

#[test]
fn truncated_file() {
    let dir = TempDir::new().unwrap();
    let p = write(&dir, "p.json", &GOOD[..GOOD.len() / 2]);
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.json", "truncated"],
    );
}

#[test]
fn malformed_file() {
    let dir = TempDir::new().unwrap();
    let p = write(&dir, "p.json", "{\"gamma\": 0.9,, }");
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.json", "malformed JSON", "line 1"],
    );
    let t = write(&dir, "p.toml", "gamma = = 0.9\n");
    fails(
        &["solve", "--problem", t.to_str().unwrap()],
        &["p.toml", "malformed TOML", "line 1"],
    );
}

#[test]
fn a_not_square() {
    let dir = TempDir::new().unwrap();
    let p = write(
        &dir,
        "p.json",
        &with_field("A", "[[0.5, 0.1, 0.0], [0.0, 0.4, 0.0]]"),
    );
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.json", "A has shape 2x3, expected a square n x n matrix"],
    );
}

#[test]
fn b_wrong_rows() {
    let dir = TempDir::new().unwrap();
    let p = write(&dir, "p.json", &with_field("B", "[[0.0], [1.0], [2.0]]"));
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.json", "B has shape 3x1, expected 2x1"],
    );
}

#[test]
fn ragged_rows() {
    let dir = TempDir::new().unwrap();
    let p = write(&dir, "p.json", &with_field("Q", "[[1.0, 0.0], [0.0]]"));
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.json", "Q is ragged: row 1 has 1 entries"],
    );
}

#[test]
fn k_wrong_shape() {
    policy_fails(
        r#"{"K": [[0.1, 0.2, 0.3]], "Sigma": [[1.0]]}"#,
        &["pol.json", "K has shape 1x3, expected 1x2"],
    );
}

#[test]
fn r_not_positive_definite() {
    let dir = TempDir::new().unwrap();
    let p = write(&dir, "p.json", &with_field("R", "[[-1.0]]"));
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &[
            "p.json",
            "R is not positive definite",
            "smallest eigenvalue -1",
        ],
    );
}

#[test]
fn q_not_symmetric_and_w_not_psd() {
    let dir = TempDir::new().unwrap();
    let p = write(&dir, "p.json", &with_field("Q", "[[1.0, 0.5], [0.0, 1.0]]"));
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.json", "Q is not symmetric", "5e-1"],
    );
    let p = write(
        &dir,
        "p2.json",
        &with_field("W", "[[0.01, 0.0], [0.0, -0.5]]"),
    );
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p2.json", "W is not positive semidefinite", "-5e-1"],
    );
    let p = write(
        &dir,
        "p3.json",
        &with_field("Q", "[[1.0, 0.0], [0.0, -2.0]]"),
    );
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p3.json", "Q is not positive semidefinite"],
    );
}

#[test]
fn gamma_and_tau_out_of_range() {
    let dir = TempDir::new().unwrap();
    for g in ["1.0", "0", "-0.5", "1.5"] {
        let p = write(&dir, "p.json", &with_field("gamma", g));
        fails(
            &["solve", "--problem", p.to_str().unwrap()],
            &["p.json", "gamma", "(0, 1)"],
        );
    }
    for t in ["0", "-1.0"] {
        let p = write(&dir, "p.json", &with_field("tau", t));
        fails(
            &["solve", "--problem", p.to_str().unwrap()],
            &["p.json", "tau"],
        );
    }
    let p = write(&dir, "p.json", &with_field("tau", "\"big\""));
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.json", "tau", "sigma_min_R"],
    );
}

#[test]
fn non_finite_entries() {
    let dir = TempDir::new().unwrap();
    let toml = "gamma = 0.9\ntau = 1.0\nA = [[0.5, nan], [0.0, 0.4]]\nB = [[0.0], [1.0]]\nQ = [[1.0, 0.0], [0.0, 1.0]]\nR = [[1.0]]\n";
    let p = write(&dir, "p.toml", toml);
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.toml", "A has a non-finite entry NaN at row 0, column 1"],
    );
    write_npy(
        &dir.path().join("Binf.npy"),
        2,
        1,
        &[0.0, f64::INFINITY],
        false,
    );
    let p = write(&dir, "p.json", &with_field("B", "\"Binf.npy\""));
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.json", "B has a non-finite entry inf at row 1, column 0"],
    );
}

#[test]
fn missing_npy_file() {
    let dir = TempDir::new().unwrap();
    let p = write(&dir, "p.json", &with_field("A", "\"nowhere.npy\""));
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.json: A", "nowhere.npy", "no such file"],
    );
}

#[test]
fn folder_given_as_a_file() {
    let dir = TempDir::new().unwrap();
    fails(
        &["solve", "--problem", dir.path().to_str().unwrap()],
        &["is a folder"],
    );
    std::fs::create_dir(dir.path().join("A.npy")).unwrap();
    let p = write(&dir, "p.json", &with_field("A", "\"A.npy\""));
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.json: A", "is a folder"],
    );
}

#[test]
fn missing_problem_file() {
    fails(
        &["solve", "--problem", "/nonexistent/p.json"],
        &["/nonexistent/p.json", "no such file"],
    );
}

#[test]
fn non_stabilizable_system() {
    let dir = TempDir::new().unwrap();
    let mut v: Value = serde_json::from_str(GOOD).unwrap();
    v["A"] = serde_json::json!([[2.0, 0.0], [0.0, 0.5]]);
    let p = write(&dir, "p.json", &v.to_string());
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.json", "not stabilizable"],
    );
}

#[test]
fn non_stabilizing_policy() {
    // sqrt(0.9) * |0.4 + 3| = 3.2255...
    policy_fails(
        r#"{"K": [[0.0, -3.0]], "Sigma": [[1.0]]}"#,
        &["pol.json", "not stabilizing", "3.2255"],
    );
}

#[test]
fn sigma_not_positive_definite() {
    policy_fails(
        r#"{"K": [[0.0, 0.0]], "Sigma": [[0.0]]}"#,
        &["pol.json", "Sigma is not positive definite"],
    );
}

#[test]
fn unknown_field_is_rejected() {
    let dir = TempDir::new().unwrap();
    let p = write(&dir, "p.json", &with_field("gama", "0.9"));
    fails(
        &["solve", "--problem", p.to_str().unwrap()],
        &["p.json", "unknown field 'gama'"],
    );
}

#[test]
fn a_closed_stdout_pipe_ends_quietly() {
    // `lqc solve | head`: the reader closes the pipe after a few bytes of a ~3 MB output;
    // lqc must stop with status 0 and nothing on stderr, not report a write error.
    use std::io::Read;
    use std::process::Stdio;
    let dir = TempDir::new().unwrap();
    let p = dir.path().join("p.json");
    lqc()
        .args([
            "generate", "--n", "300", "--k", "150", "--seed", "1", "--output",
        ])
        .arg(&p)
        .assert()
        .success();
    let bin = assert_cmd::cargo::cargo_bin("lqc");
    let mut child = std::process::Command::new(bin)
        .args(["solve", "--problem"])
        .arg(&p)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 16];
    child.stdout.take().unwrap().read_exact(&mut first).unwrap(); // then dropped: closed
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "status {:?}", out.status);
    assert!(
        out.stderr.is_empty(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(first.starts_with(b"{"));
}

/// From 500 states on `solve` takes SDA in single precision first and says so; with
/// `--precision double` it does not. Both meet the residual tolerance and agree within the
/// problem's conditioning; a small problem stays in double precision.
#[test]
fn solve_records_which_precision_ran() {
    let dir = TempDir::new().unwrap();
    let p = dir.path().join("p500.json");
    common::generate(&p, 500, 125, 3, &["--npy"]);
    let p = p.to_str().unwrap();
    let solve = |extra: &[&str]| -> Value {
        let mut args = vec!["solve", "--problem", p];
        args.extend_from_slice(extra);
        serde_json::from_slice(&common::run_ok(args).stdout).unwrap()
    };
    let mixed = solve(&[]);
    let double = solve(&["--precision", "double"]);
    assert_eq!(mixed["sda_precision"], "single, then double");
    assert_eq!(double["sda_precision"], "double");
    for s in [&mixed, &double] {
        assert!(s["riccati_residual"].as_f64().unwrap() <= 1e-12);
    }
    let entries = |v: &Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
            .collect()
    };
    let (p_mixed, p_double) = (entries(&mixed["P"]), entries(&double["P"]));
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let diff: Vec<f64> = p_mixed.iter().zip(&p_double).map(|(a, b)| a - b).collect();
    let d = norm(&diff) / norm(&p_double);
    assert!(d <= 1e-11, "P differs by {d:.1e}");
    let (c1, c2) = (
        mixed["cost"].as_f64().unwrap(),
        double["cost"].as_f64().unwrap(),
    );
    assert!((c1 - c2).abs() <= 1e-12 * c2.abs(), "{c1} vs {c2}");
    let small = dir.path().join("p6.json");
    common::generate(&small, 6, 3, 4, &[]);
    assert_eq!(solve_json(&small)["sda_precision"], "double");
    let out = common::run_ok([
        "solve",
        "--problem",
        small.to_str().unwrap(),
        "--precision",
        "single",
    ]);
    let forced: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(forced["sda_precision"], "single, then double");
    assert!(forced["riccati_residual"].as_f64().unwrap() <= 1e-12);
    fails(
        &["solve", "--problem", p, "--precision", "half"],
        &["--precision", "half"],
    );
}
