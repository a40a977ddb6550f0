//! Exact evaluation: gradients against central finite differences, optimality
//! conditions of Theorem 2.1, the value function, and typed errors.
#![allow(non_snake_case)]

mod common;

use common::*;
use faer::Mat;
use lqc::{
    evaluate, evaluate_value, random_problem, solve_optimal, EvalError, GaussianPolicy, Problem,
    RandomSpec,
};

fn problem(n: usize, k: usize, seed: u64) -> Problem {
    let mut r = rng(seed + 1000);
    let p = random_problem(&RandomSpec {
        tau: Some(0.7),
        ..RandomSpec::new(n, k, seed)
    })
    .unwrap();
    let D0 = spd(&mut r, n, 0.5);
    p.with_D0(D0).unwrap()
}

fn cost(p: &Problem, K: &Mat<f64>, Sigma: &Mat<f64>) -> f64 {
    evaluate_value(p, &GaussianPolicy::new(K.clone(), Sigma.clone()).unwrap())
        .unwrap()
        .cost
}

#[test]
fn gradients_match_central_finite_differences() {
    for &(n, k, seed) in &[(3usize, 2usize, 1u64), (6, 3, 2)] {
        let p = problem(n, k, seed);
        let mut r = rng(seed);
        let K = Mat::from_fn(k, n, |_, _| 0.01) + gaussian(&mut r, k, n) * faer::Scale(0.05);
        let Sigma = spd(&mut r, k, 0.5);
        let ev = evaluate(&p, &GaussianPolicy::new(K.clone(), Sigma.clone()).unwrap()).unwrap();
        let h = 1e-5;
        // grad_K: perturb each entry.
        let mut fd = Mat::<f64>::zeros(k, n);
        for i in 0..k {
            for j in 0..n {
                let mut Kp = K.clone();
                let mut Km = K.clone();
                Kp[(i, j)] += h;
                Km[(i, j)] -= h;
                fd[(i, j)] = (cost(&p, &Kp, &Sigma) - cost(&p, &Km, &Sigma)) / (2.0 * h);
            }
        }
        // Central differences have error O(h^2 C''') + O(eps C / h) ~ 1e-9 relative here.
        assert!(
            rel(&ev.grad_K, &fd) < 1e-6,
            "n={n}: grad_K off by {}",
            rel(&ev.grad_K, &fd)
        );
        // grad_Sigma: symmetric perturbations E_ij + E_ji give <G, E_ij + E_ji> = 2 G_ij (i != j).
        let mut fdS = Mat::<f64>::zeros(k, k);
        for i in 0..k {
            for j in 0..=i {
                let mut Sp = Sigma.clone();
                let mut Sm = Sigma.clone();
                Sp[(i, j)] += h;
                Sm[(i, j)] -= h;
                if i != j {
                    Sp[(j, i)] += h;
                    Sm[(j, i)] -= h;
                }
                let d = (cost(&p, &K, &Sp) - cost(&p, &K, &Sm)) / (2.0 * h);
                let v = if i == j { d } else { d / 2.0 };
                fdS[(i, j)] = v;
                fdS[(j, i)] = v;
            }
        }
        assert!(
            rel(&ev.grad_Sigma, &fdS) < 1e-6,
            "n={n}: grad_Sigma off by {}",
            rel(&ev.grad_Sigma, &fdS)
        );
    }
}

#[test]
fn optimum_satisfies_first_order_conditions_and_is_minimal() {
    for &(n, k, seed) in &[(2usize, 1usize, 5u64), (8, 3, 6), (40, 10, 7)] {
        let p = problem(n, k, seed);
        let opt = solve_optimal(&p).unwrap();
        let ev = evaluate(&p, &opt.policy).unwrap();
        let scale = p.R().norm_l2() + p.B().norm_l2().powi(2) * opt.P.norm_l2();
        assert!(
            ev.value.E.norm_l2() < 1e-11 * scale,
            "E_K* = {}",
            ev.value.E.norm_l2()
        );
        assert!(
            ev.grad_Sigma.norm_l2() < 1e-11 * scale,
            "grad_Sigma = {}",
            ev.grad_Sigma.norm_l2()
        );
        // C(K*, Sigma*) from the evaluator equals C* from Theorem 2.1.
        assert!((ev.value.cost - opt.cost).abs() < 1e-12 * opt.cost.abs().max(1.0));
        assert!(rel(&ev.value.P, &opt.P) < 1e-12);
        // Perturbed policies cost more.
        let mut r = rng(seed + 7);
        for t in 0..5 {
            let eps = 10f64.powi(-t - 1);
            let K = opt.policy.K().to_owned() + gaussian(&mut r, k, n) * faer::Scale(eps);
            let Sigma = opt.policy.Sigma().to_owned() + spd(&mut r, k, 0.0) * faer::Scale(eps);
            let c = cost(&p, &K, &Sigma);
            assert!(
                c >= opt.cost - 1e-12 * opt.cost.abs(),
                "perturbation {eps}: {c} < {}",
                opt.cost
            );
        }
    }
}

#[test]
fn value_function_averages_to_the_cost() {
    // C = E[J(x0)] = Tr(P D0) + q: with D0 = sum of x x^T / m for a few x, the mean of J(x) is C.
    let p = problem(3, 1, 9);
    let pol = GaussianPolicy::paper_initial(&p);
    let v = evaluate_value(&p, &pol).unwrap();
    let xs = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    // With D0 = I the mean of J over the standard basis times n equals Tr(P) + n q.
    let p_id = p.with_D0(Mat::identity(3, 3)).unwrap();
    let v_id = evaluate_value(&p_id, &pol).unwrap();
    let sum: f64 = xs.iter().map(|x| v_id.value_at(x)).sum();
    assert!((sum - (v_id.cost - v_id.q) - 3.0 * v_id.q).abs() < 1e-10 * sum.abs());
    assert!(v.cost.is_finite());
}

#[test]
fn non_stabilizing_policy_is_an_error_with_the_radius() {
    let p = problem(4, 2, 11);
    let K = Mat::from_fn(2, 4, |_, _| -10.0);
    let pol = GaussianPolicy::new(K.clone(), Mat::identity(2, 2)).unwrap();
    match evaluate(&p, &pol) {
        Err(EvalError::NotStabilizing { spectral_radius }) => {
            let L = p.A().to_owned() - p.B() * &K;
            let expected = p.gamma().sqrt() * rho(&L);
            assert!(
                (spectral_radius - expected).abs() < 1e-8 * expected,
                "{spectral_radius} vs {expected}"
            );
            assert!(spectral_radius >= 1.0);
        }
        other => panic!("expected NotStabilizing, got {other:?}"),
    }
}

#[test]
fn policy_validation_names_the_matrix() {
    let p = problem(3, 2, 12);
    let bad_shape = GaussianPolicy::new_for(&p, Mat::zeros(3, 3), Mat::identity(2, 2)).unwrap_err();
    assert!(
        bad_shape
            .to_string()
            .contains("K has shape 3x3, expected 2x3"),
        "{bad_shape}"
    );
    let not_pd =
        GaussianPolicy::new(Mat::zeros(2, 3), faer::mat![[1.0, 2.0], [2.0, 1.0]]).unwrap_err();
    assert!(
        not_pd
            .to_string()
            .contains("Sigma is not positive definite"),
        "{not_pd}"
    );
}

#[test]
fn diagonal_w_and_d0_are_validated_from_their_diagonal() {
    // W = w I and D0 = I take a fast path (no factorization); it must decide exactly as
    // the general one and report the smallest eigenvalue.
    use lqc::ProblemError;
    let base = || {
        Problem::new(
            faer::mat![[0.5, 0.1], [0.0, 0.4]],
            faer::mat![[1.0], [0.5]],
            Mat::<f64>::identity(2, 2),
            faer::mat![[1.0]],
            0.9,
            1.0,
        )
        .unwrap()
    };
    assert!(base().with_W(faer::mat![[0.01, 0.0], [0.0, 0.0]]).is_ok());
    match base().with_W(faer::mat![[0.01, 0.0], [0.0, -0.2]]) {
        Err(ProblemError::NotPositiveSemidefinite {
            matrix: "W",
            min_eigenvalue,
        }) => {
            assert_eq!(min_eigenvalue, -0.2)
        }
        other => panic!("expected W not PSD, got {other:?}"),
    }
    match base().with_D0(faer::mat![[1.0, 0.0], [0.0, 0.0]]) {
        Err(ProblemError::NotPositiveDefinite {
            matrix: "D0",
            min_eigenvalue,
            ..
        }) => {
            assert_eq!(min_eigenvalue, 0.0)
        }
        other => panic!("expected D0 not PD, got {other:?}"),
    }
    // A non-diagonal indefinite W still goes through the general path.
    assert!(matches!(
        base().with_W(faer::mat![[0.01, 0.1], [0.1, 0.01]]),
        Err(ProblemError::NotPositiveSemidefinite { matrix: "W", .. })
    ));
}

/// At `PARALLEL_MIN_N` states the evaluation, at `PARALLEL_SOLVE_MIN_N` the optimum, run
/// on the pool's threads; inside `lqc_sim::kernels::sequential` (what `lqc::tuning::for_size` and
/// `lqc::tuning::for_solve_size` do below them) on the calling thread alone: the same bits either way.
#[test]
fn sequential_and_parallel_kernels_give_the_same_bits() {
    let n = lqc::tuning::PARALLEL_MIN_N;
    let p = problem(n, n / 4, 5);
    let policy = GaussianPolicy::paper_initial_of(n, n / 4);
    let m = lqc::tuning::PARALLEL_SOLVE_MIN_N;
    let q = problem(m, m / 4, 6);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let (par_ev, par_opt) = pool.install(|| {
        assert_eq!(lqc_sim::kernels::threads(), 2);
        (evaluate(&p, &policy).unwrap(), solve_optimal(&q).unwrap())
    });
    let (seq_ev, seq_opt) = pool.install(|| {
        lqc_sim::kernels::sequential(|| {
            (evaluate(&p, &policy).unwrap(), solve_optimal(&q).unwrap())
        })
    });
    assert_eq!(par_ev.value.cost.to_bits(), seq_ev.value.cost.to_bits());
    assert_eq!(par_ev.value.P, seq_ev.value.P);
    assert_eq!(par_ev.S, seq_ev.S);
    assert_eq!(par_ev.grad_K, seq_ev.grad_K);
    assert_eq!(par_opt.cost.to_bits(), seq_opt.cost.to_bits());
    assert_eq!(par_opt.policy.K(), seq_opt.policy.K());
}

/// From `PARALLEL_EIGENVALUES_MIN_N` states on, the spectral radius splits faer's
/// eigenvalue work in `EIGENVALUE_SPLIT` parts whatever the thread count: in a pool of
/// two, a pool of one, and inside `lqc_sim::kernels::sequential` in a pool of two (a
/// sweep's job beside others) and on a thread outside any pool (each its own one-thread
/// pool), it is the same bits.
#[test]
fn a_large_spectral_radius_is_the_same_bits_on_one_thread_or_two() {
    let n = lqc::tuning::PARALLEL_EIGENVALUES_MIN_N;
    let mut r = rng(41);
    let a = gaussian(&mut r, n, n) * faer::Scale(0.9 / (n as f64).sqrt());
    let pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    };
    let two = pool(2).install(|| lqc::spectral_radius(a.as_ref()));
    let one = pool(1).install(|| lqc::spectral_radius(a.as_ref()));
    let sequential_in_two =
        pool(2).install(|| lqc_sim::kernels::sequential(|| lqc::spectral_radius(a.as_ref())));
    let here = std::thread::scope(|s| {
        s.spawn(|| lqc_sim::kernels::sequential(|| lqc::spectral_radius(a.as_ref())))
            .join()
            .unwrap()
    });
    assert_eq!(two.to_bits(), one.to_bits());
    assert_eq!(two.to_bits(), sequential_in_two.to_bits());
    assert_eq!(two.to_bits(), here.to_bits());
    // A Gaussian n×n matrix scaled by 0.9/sqrt(n) has radius near 0.9 (the circular law).
    assert!((two - 0.9).abs() < 0.05, "{two}");
}

/// From `KRYLOV_RADIUS_MIN_N` states the evaluation's radius comes from the power of
/// `sqrt(gamma) (A - B K)` its Stein doubling kept; it agrees with every eigenvalue of
/// the closed loop to 1e-10, and is the same bits with one thread or two.
#[test]
fn the_radius_from_the_doublings_power_agrees_with_every_eigenvalue() {
    let n = lqc::tuning::KRYLOV_RADIUS_MIN_N + 20;
    let p = problem(n, 20, 3);
    let pol = GaussianPolicy::paper_initial(&p);
    let L = lqc::evaluate::closed_loop(&p, pol.K());
    let F = &L * faer::Scale(p.gamma().sqrt());
    let every = lqc::tuning::spectral_radius_with(F.as_ref(), faer::Par::Seq);
    let pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    };
    let two = pool(2).install(|| evaluate(&p, &pol).unwrap().spectral_radius);
    let one = pool(1).install(|| evaluate(&p, &pol).unwrap().spectral_radius);
    assert!(
        (two - every).abs() <= 1e-10 * every,
        "{two} against {every}"
    );
    assert_eq!(two.to_bits(), one.to_bits());
}
