//! The registry of learners (names, settings by name, generated docs, the one preflight)
//! and its newest learner, REINFORCE: its gradient is unbiased (Monte Carlo against the
//! exact gradients) and it learns within its default budget.
#![allow(non_snake_case)]

use faer::Mat;
use lqc::learner::registry::{find, learners};
use lqc::model_free::{reinforce_gradients, CancelToken, EntropyMode, Objective, Simulator};
use lqc::{
    evaluate, learn, random_problem, Algorithm, GaussianPolicy, Job, Kind, RandomSpec, Source,
};
use serde_json::{json, Map, Value};

fn map(v: Value) -> Map<String, Value> {
    v.as_object().unwrap().clone()
}

#[test]
fn every_learner_has_a_unique_name_documented_settings_and_round_trips() {
    let names: Vec<&str> = learners().iter().map(|r| r.name).collect();
    let mut unique = names.clone();
    unique.sort_unstable();
    unique.dedup();
    assert_eq!(unique.len(), names.len(), "{names:?}");
    for r in learners() {
        let defaults = r.defaults();
        assert_eq!(defaults.tag(), r.name);
        assert_eq!(defaults.kind(), r.kind);
        // Serialized with its tag, read back through the registry: the same settings.
        let text = serde_json::to_string(&defaults).unwrap();
        let back: Algorithm = serde_json::from_str(&text).unwrap();
        assert_eq!(back, defaults, "{text}");
        // Every key the defaults serialize is documented, with that default.
        let docs = r.settings();
        for (key, value) in defaults.settings_map() {
            let d = docs
                .iter()
                .find(|d| d.key == key)
                .unwrap_or_else(|| panic!("{}: {key} undocumented", r.name));
            assert_eq!(d.default, value, "{}: {key}", r.name);
            assert!(!d.doc.is_empty(), "{}: {key} has no doc", r.name);
        }
        assert!(defaults.default_iterations() > 0);
    }
    // The keys of the variant the defaults do not use are listed too (the critic's).
    let rpg = find("model-free-rpg", None).unwrap().settings();
    let every = rpg.iter().find(|d| d.key == "critic_every").unwrap();
    assert_eq!(every.default, json!(35));
    let gradient = rpg.iter().find(|d| d.key == "gradient").unwrap();
    assert_eq!(gradient.doc, "One of: zeroth-order, critic.");
}

#[test]
fn settings_by_name_pick_variants_refuse_unknown_keys_and_list_the_known_ones() {
    // A kind's short names.
    let ipo = find("ipo", Some(Kind::ModelFree)).unwrap();
    assert_eq!(ipo.name, "model-free-ipo");
    assert_eq!(find("ipo", Some(Kind::Exact)).unwrap().name, "ipo");
    let e = find("newton", Some(Kind::Exact)).err().unwrap().to_string();
    assert!(
        e.contains("unknown algorithm `newton`") && e.contains("gauss-newton"),
        "{e}"
    );
    // RPG's constant steps: eta1 and eta2 together pick them; one alone is refused.
    let constant = Algorithm::from_settings(
        "rpg",
        Some(Kind::Exact),
        &map(json!({"eta1": 0.01, "eta2": 0.02})),
        &[],
    )
    .unwrap();
    assert_eq!(
        constant.settings_map(),
        map(json!({"step": "constant", "eta1": 0.01, "eta2": 0.02, "sigma_halvings": 0}))
    );
    let e = Algorithm::from_settings("rpg", None, &map(json!({"eta1": 0.01})), &[])
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("eta1 and eta2"), "{e}");
    // An unknown key names the learner and the known keys (and those taken elsewhere).
    let e = Algorithm::from_settings(
        "reinforce",
        Some(Kind::ModelFree),
        &map(json!({"radius": 0.1})),
        &["seed"],
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("unknown setting `radius` for algorithm model-free-reinforce")
            && e.contains("baseline")
            && e.contains("seed"),
        "{e}"
    );
    // A huge key is cut in the message.
    let long = "x".repeat(5000);
    let e = Algorithm::from_settings("ipo", None, &map(json!({ long.clone(): 1 })), &[])
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.len() < 600 && e.contains("4800 more characters"),
        "{}",
        e.len()
    );
}

#[test]
fn the_preflight_estimates_memory_and_notes_a_large_lstdq_system() {
    let ipo = Algorithm::default_for("model-free-ipo").unwrap();
    let ipo = ipo
        .with_settings(&map(json!({"critic": "on-policy"})), &[])
        .unwrap();
    let big = ipo.preflight(50, 10, 0.9, 8);
    assert_eq!(big.rollouts, 1000);
    assert!(big.bytes > 0.0);
    assert!(
        big.notes
            .iter()
            .any(|n| n.contains("1831 Q-function features")),
        "{:?}",
        big.notes
    );
    assert!(ipo.preflight(5, 3, 0.9, 8).notes.is_empty());
    // Exact learners hold the problem's matrices only.
    let rpg = Algorithm::default_for("rpg").unwrap();
    assert_eq!(rpg.preflight(5, 3, 0.9, 100).state_steps, 0.0);
}

/// REINFORCE's gradient is unbiased: over batches of 50 rollouts (60 steps at gamma = 0.5,
/// so the truncation is below 1e-17), every entry of the mean estimate is within 4
/// standard errors of the exact `grad_K C` and `grad_Sigma C`, with and without the
/// baseline, with the exact and the sampled entropy term. With the baseline's 4000
/// batches the interval is narrow enough to refuse a gradient 10% off (the test's power).
#[test]
fn reinforce_gradients_are_unbiased() {
    let p = random_problem(&RandomSpec {
        gamma: 0.5,
        tau: Some(0.5),
        ..RandomSpec::new(3, 2, 7)
    })
    .unwrap();
    let K = Mat::from_fn(2, 3, |i, j| 0.1 * (i as f64 - j as f64));
    let Sigma = Mat::from_fn(2, 2, |i, j| if i == j { 0.6 } else { 0.1 });
    let policy = GaussianPolicy::new(K.clone(), Sigma.clone()).unwrap();
    let exact = evaluate(&p, &policy).unwrap();
    let objective = Objective {
        gamma: p.gamma(),
        tau: p.tau(),
    };
    for (baseline, entropy, batches) in [
        (true, EntropyMode::Exact, 4000),
        (false, EntropyMode::Exact, 400),
        (true, EntropyMode::Sampled, 1000),
    ] {
        let mut env = Simulator::new(&p);
        let (mut sum, mut sq) = (vec![0.0; 10], vec![0.0; 10]);
        for b in 0..batches {
            let g = reinforce_gradients(
                &mut env,
                objective,
                K.as_ref(),
                Sigma.as_ref(),
                50,
                60,
                baseline,
                entropy,
                1000 + b,
                &CancelToken::new(),
            )
            .unwrap();
            let entries: Vec<f64> = (0..2)
                .flat_map(|i| (0..3).map(move |j| (i, j)))
                .map(|(i, j)| g.grad_K[(i, j)])
                .chain([
                    g.grad_Sigma[(0, 0)],
                    g.grad_Sigma[(0, 1)],
                    g.grad_Sigma[(1, 0)],
                    g.grad_Sigma[(1, 1)],
                ])
                .collect();
            for (e, v) in entries.iter().enumerate() {
                sum[e] += v;
                sq[e] += v * v;
            }
        }
        let truth: Vec<f64> = (0..2)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .map(|(i, j)| exact.grad_K[(i, j)])
            .chain([
                exact.grad_Sigma[(0, 0)],
                exact.grad_Sigma[(0, 1)],
                exact.grad_Sigma[(1, 0)],
                exact.grad_Sigma[(1, 1)],
            ])
            .collect();
        let n = batches as f64;
        let mut refuses_ten_percent_off = false;
        for e in 0..10 {
            let mean = sum[e] / n;
            let se = ((sq[e] / n - mean * mean).max(0.0) / (n - 1.0)).sqrt();
            assert!(
                (mean - truth[e]).abs() <= 4.0 * se + 1e-12,
                "baseline {baseline}, {entropy:?}, entry {e}: mean {mean} vs exact {} (se {se})",
                truth[e]
            );
            refuses_ten_percent_off |= (mean - 0.9 * truth[e]).abs() > 4.0 * se;
        }
        if batches >= 4000 {
            assert!(
                refuses_ten_percent_off,
                "the interval cannot tell a 10% bias"
            );
        }
    }
}

/// At n = 4, k = 2 (the model-free benchmark problem), REINFORCE with its defaults lowers
/// the exact normalized error from 8.8 to below 1e-1.
#[test]
fn reinforce_learns_within_its_default_budget() {
    let p = random_problem(&RandomSpec::new(4, 2, 1)).unwrap();
    let job = Job::new(Algorithm::default_for("model-free-reinforce").unwrap());
    let out = learn(Source::Problem(&p), &job, &mut lqc::Silent).unwrap();
    let first = out.run.history.first().unwrap().normalized_error;
    let last = out.run.history.last().unwrap().normalized_error;
    assert!(first > 1.0, "{first}");
    assert!((0.0..1e-1).contains(&last), "error {last}");
    assert_eq!(out.algorithm.tag(), "model-free-reinforce");
    assert_eq!(
        out.algorithm.horizon(),
        Some(lqc::model_free::default_horizon(0.9))
    );
}
