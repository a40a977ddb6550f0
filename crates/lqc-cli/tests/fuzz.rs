//! A fuzz harness on stable Rust: structured mutations of valid problem, policy and `.npy`
//! files and of the command line, each run through the binary with a time limit. Every
//! input must give exit 0 or a one-line rejection with exit 2: no panic, no abort, no
//! hang (10 s), no other exit code.
//!
//! CI runs it for `LQC_FUZZ_SECONDS` (default 20 s); for longer:
//! `LQC_FUZZ_SECONDS=600 cargo test --release -p lqc-cli --test fuzz -- --nocapture`.
//! It prints how many inputs it ran and how they ended (RELIABILITY.md records runs).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const PROBLEM: &str = r#"{
  "gamma": 0.9, "tau": 1.0,
  "A": [[0.5, 0.1], [0.0, 0.4]],
  "B": [[0.0], [1.0]],
  "Q": [[1.0, 0.0], [0.0, 1.0]],
  "R": [[1.0]],
  "W": [[0.01, 0.0], [0.0, 0.01]],
  "D0": [[1.0, 0.0], [0.0, 1.0]]
}"#;

const PROBLEM_TOML: &str = "gamma = 0.9\ntau = \"sigma_min_R\"\nA = [[0.5, 0.1], [0.0, 0.4]]\nB = \"B.npy\"\nQ = [[1.0, 0.0], [0.0, 1.0]]\nR = [[1.0]]\n";

const POLICY: &str = r#"{"K": [[0.01, 0.01]], "Sigma": [[1.0]]}"#;

fn npy_bytes(descr: &str, shape: &str, values: &[f64]) -> Vec<u8> {
    let mut h = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': ({shape}), }}");
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&(h.len() as u16).to_le_bytes());
    b.extend_from_slice(h.as_bytes());
    for v in values {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

const TOKENS: [&str; 16] = [
    "1e400",
    "-1e400",
    "nan",
    "-0",
    "1e-320",
    "null",
    "true",
    "\"x\"",
    "[]",
    "{}",
    "[[]]",
    "18446744073709551616",
    "[[1, 2], [3]]",
    "\"../../../etc/passwd\"",
    "\"B.npy\"",
    "1e308",
];

/// A structured mutation of `text`.
fn mutate_text(rng: &mut StdRng, text: &str) -> Vec<u8> {
    let mut b = text.as_bytes().to_vec();
    match rng.random_range(0..7) {
        0 => b.truncate(rng.random_range(0..b.len())),
        1 => {
            for _ in 0..rng.random_range(1..4) {
                let i = rng.random_range(0..b.len());
                b[i] ^= 1 << rng.random_range(0..8);
            }
        }
        2 | 3 => {
            // Replace a number (or any token between separators) with a hostile one.
            let s = String::from_utf8_lossy(&b).into_owned();
            let starts: Vec<usize> = s
                .char_indices()
                .filter(|(i, c)| {
                    c.is_ascii_digit()
                        && (*i == 0
                            || !s.as_bytes()[i - 1].is_ascii_digit() && s.as_bytes()[i - 1] != b'.')
                })
                .map(|(i, _)| i)
                .collect();
            if let Some(&at) = starts.get(rng.random_range(0..starts.len().max(1))) {
                let end = s[at..]
                    .find([',', ']', '\n', '}'])
                    .map_or(s.len(), |e| at + e);
                let t = TOKENS[rng.random_range(0..TOKENS.len())];
                b = format!("{}{}{}", &s[..at], t, &s[end..]).into_bytes();
            }
        }
        4 => {
            // A huge matrix row.
            let s = String::from_utf8_lossy(&b).into_owned();
            let row: Vec<String> = (0..rng.random_range(1..5000))
                .map(|i| format!("{}.5", i % 10))
                .collect();
            b = s
                .replacen("[0.5, 0.1]", &format!("[{}]", row.join(", ")), 1)
                .into_bytes();
        }
        5 => {
            // A duplicated or unknown key.
            let s = String::from_utf8_lossy(&b).into_owned();
            let key = [
                "\"gamma\": 0.5, ",
                "\"tau\": 2, ",
                "\"gama\": 0.9, ",
                "\"K\": 1, ",
            ][rng.random_range(0..4)];
            b = s.replacen('{', &format!("{{{key}"), 1).into_bytes();
        }
        _ => b.extend_from_slice(&b.clone()),
    }
    b
}

fn mutate_npy(rng: &mut StdRng) -> Vec<u8> {
    let shapes = [
        "2, 1",
        "1, 2",
        "2,",
        "",
        "4294967296, 4294967296",
        "0, 1",
        "2, 1, 1",
        "99999999, 99999999",
        "-1, 1",
    ];
    let descrs = ["<f8", ">f8", "<f4", "<i8", "|b1", "<c16", "O"];
    let mut b = npy_bytes(
        descrs[rng.random_range(0..descrs.len())],
        shapes[rng.random_range(0..shapes.len())],
        &[0.0, 1.0],
    );
    match rng.random_range(0..4) {
        0 => b.truncate(rng.random_range(0..b.len())),
        1 => {
            let i = rng.random_range(0..b.len());
            b[i] ^= 1 << rng.random_range(0..8);
        }
        2 => {
            // Version 2 with a declared header length far beyond the file.
            b[6] = 2;
            let len: u32 = rng.random_range(100..u32::MAX);
            b.splice(8..10, len.to_le_bytes());
        }
        _ => {}
    }
    b
}

struct Outcome {
    ok: usize,
    rejected: usize,
}

/// Run the binary; fail the test on a panic, an abort, a hang or a non-1-line rejection.
fn check(args: &[&str], what: &str, out: &mut Outcome) {
    let mut child = Command::new(assert_cmd::cargo::cargo_bin("lqc"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut stderr = String::new();
            use std::io::Read;
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut stderr)
                .unwrap();
            assert!(
                !stderr.contains("panicked") && !stderr.contains("internal error"),
                "{what}: {args:?}: {stderr}"
            );
            match status.code() {
                Some(0) => out.ok += 1,
                Some(2) => {
                    assert_eq!(
                        stderr.trim_end().lines().count(),
                        1,
                        "{what}: {args:?}: {stderr}"
                    );
                    out.rejected += 1;
                }
                other => {
                    panic!("{what}: {args:?}: exit {other:?} (an abort is a signal): {stderr}")
                }
            }
            return;
        }
        if start.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("{what}: {args:?}: hangs (over 10 s)");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn mutated_inputs_are_accepted_or_rejected_in_one_line() {
    let seconds: u64 = std::env::var("LQC_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let seed: u64 = std::env::var("LQC_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20261215);
    let mut rng = StdRng::seed_from_u64(seed);
    let dir = tempfile::TempDir::new().unwrap();
    let d = dir.path();
    let good = write(d, "good.json", PROBLEM.as_bytes());
    let (mut out, mut cases, start) = (Outcome { ok: 0, rejected: 0 }, 0usize, Instant::now());
    let flags: [(&str, &[&str]); 6] = [
        (
            "model-free",
            &[
                "--algorithm",
                "rpg",
                "--iterations",
                "1",
                "--rollouts",
                "--horizon",
                "set:radius",
                "set:eta1",
                "set:step_scale",
                "set:decay_after",
            ],
        ),
        (
            "model-free",
            &[
                "--algorithm",
                "ipo",
                "--iterations",
                "1",
                "--rollouts",
                "--horizon",
            ],
        ),
        (
            "train",
            &[
                "--algorithm",
                "rpg",
                "--iterations",
                "2",
                "set:eta1",
                "set:eta2",
                "--tolerance",
                "--max-seconds",
            ],
        ),
        (
            "generate",
            &["--k", "1", "--n", "--seed", "--gamma", "--tau", "--noise"],
        ),
        ("bounds", &["--rho", "--epsilon"]),
        ("transfer", &["--iterations", "2", "--perturb", "--rho"]),
    ];
    let values = [
        "nan",
        "-1",
        "0",
        "abc",
        "1e308",
        "inf",
        "",
        "-0",
        "1e-320",
        "uniform:1:0",
        "18446744073709551616",
        "3",
    ];
    while start.elapsed() < Duration::from_secs(seconds) {
        cases += 1;
        match rng.random_range(0..5) {
            0 => {
                let p = write(d, "p.json", &mutate_text(&mut rng, PROBLEM));
                check(
                    &["solve", "--problem", p.to_str().unwrap()],
                    "problem (JSON)",
                    &mut out,
                );
            }
            1 => {
                write(d, "B.npy", &npy_bytes("<f8", "2, 1", &[0.0, 1.0]));
                let p = write(d, "p.toml", &mutate_text(&mut rng, PROBLEM_TOML));
                check(
                    &["solve", "--problem", p.to_str().unwrap()],
                    "problem (TOML)",
                    &mut out,
                );
            }
            2 => {
                let pol = write(d, "pol.json", &mutate_text(&mut rng, POLICY));
                check(
                    &[
                        "evaluate",
                        "--problem",
                        good.to_str().unwrap(),
                        "--policy",
                        pol.to_str().unwrap(),
                    ],
                    "policy",
                    &mut out,
                );
            }
            3 => {
                write(d, "B.npy", &mutate_npy(&mut rng));
                let p = write(d, "n.toml", PROBLEM_TOML.as_bytes());
                check(
                    &["solve", "--problem", p.to_str().unwrap()],
                    ".npy",
                    &mut out,
                );
            }
            _ => {
                let (cmd, fixed) = flags[rng.random_range(0..flags.len())];
                let split = fixed
                    .iter()
                    .position(|f| {
                        (f.starts_with("--") || f.starts_with("set:"))
                            && fixed.iter().filter(|g| g.starts_with("--")).count() > 0
                            && !["--algorithm", "--iterations", "--k"].contains(f)
                    })
                    .unwrap_or(fixed.len());
                let (head, tunable) = fixed.split_at(split.min(fixed.len()));
                let mut args: Vec<String> = vec![cmd.to_string()];
                if cmd == "generate" {
                    args.extend(["--output".into(), d.join("gen.json").display().to_string()]);
                } else {
                    args.extend([
                        "--problem".into(),
                        good.display().to_string(),
                        "--quiet".into(),
                    ]);
                    if cmd == "bounds" {
                        args.pop();
                    }
                }
                args.extend(head.iter().map(|s| s.to_string()));
                if let Some(flag) = tunable.get(rng.random_range(0..tunable.len().max(1))) {
                    let value = values[rng.random_range(0..values.len())];
                    match flag.strip_prefix("set:") {
                        Some(key) => args.extend(["--set".into(), format!("{key}={value}")]),
                        None => args.extend([flag.to_string(), value.to_string()]),
                    }
                }
                let refs: Vec<&str> = args.iter().map(String::as_str).collect();
                check(&refs, "command line", &mut out);
            }
        }
    }
    eprintln!(
        "fuzz: {cases} inputs in {:.0} s (seed {seed}): {} accepted, {} rejected with exit 2; 0 panics, 0 aborts, 0 hangs",
        start.elapsed().as_secs_f64(),
        out.ok,
        out.rejected
    );
    assert!(cases > 0);
}
