//! What the binary's tests share: the command, a valid problem, and the check that a
//! rejection is exit 2 with one line on stderr.
#![allow(dead_code)]

use std::time::Duration;

use assert_cmd::Command;

/// The `lqc` binary under test.
pub fn lqc() -> Command {
    Command::cargo_bin("lqc").unwrap()
}

/// A valid 2-state, 1-action problem.
pub const GOOD: &str = r#"{
  "gamma": 0.9, "tau": 1.0,
  "A": [[0.5, 0.1], [0.0, 0.4]],
  "B": [[0.0], [1.0]],
  "Q": [[1.0, 0.0], [0.0, 1.0]],
  "R": [[1.0]],
  "W": [[0.01, 0.0], [0.0, 0.01]]
}"#;

/// Exit 2, exactly one line on stderr containing every needle, no panic or backtrace, and
/// nothing (no partial result) on stdout.
pub fn fails(args: &[&str], needles: &[&str]) {
    let out = lqc()
        .args(args)
        .timeout(Duration::from_secs(60))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "args {args:?}: stderr {stderr}");
    assert!(
        !stderr.contains("panicked")
            && !stderr.contains("backtrace")
            && !stderr.contains("internal error"),
        "{stderr}"
    );
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "more than one line: {stderr}"
    );
    for n in needles {
        assert!(stderr.contains(n), "stderr {stderr:?} lacks {n:?}");
    }
    assert!(
        out.stdout.is_empty(),
        "no (partial) results on failure: {:?}",
        String::from_utf8_lossy(&out.stdout)
    );
}

/// The binary with `args` succeeds.
pub fn succeeds(args: &[&str]) {
    lqc().args(args).assert().success();
}

/// `lqc ARGS`, which must succeed (its stderr is the message if it does not); its output.
pub fn run_ok<I, S>(args: I) -> std::process::Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let out = lqc()
        .args(args)
        .timeout(Duration::from_secs(600))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `lqc generate --n N --k K --seed SEED --output PATH` followed by `extra` (e.g.
/// `["--npy"]`), which must succeed.
pub fn generate(path: &std::path::Path, n: usize, k: usize, seed: u64, extra: &[&str]) {
    let (n, k, seed) = (n.to_string(), k.to_string(), seed.to_string());
    let mut args = vec![
        "generate", "--n", &n, "--k", &k, "--seed", &seed, "--output",
    ];
    args.push(path.to_str().unwrap());
    args.extend_from_slice(extra);
    succeeds(&args);
}

/// The arguments of `lqc sweep SPEC --output OUT --quiet`.
pub fn sweep_args(spec: &std::path::Path, out: &std::path::Path) -> Vec<String> {
    let path = |p: &std::path::Path| p.to_str().expect("a UTF-8 path").to_string();
    vec![
        "sweep".into(),
        path(spec),
        "--output".into(),
        path(out),
        "--quiet".into(),
    ]
}

/// `args` as the `&[&str]` that [`fails`] and [`succeeds`] take.
pub fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}
