//! Issue #19, the core: several policies suggested at once
//! (`Optimizer::suggest_batch`) with pending trials believed at their
//! predicted mean (the kriging believer).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vbo::optimizer::{stream, Stream};
use vbo::surrogate::fit::FitSettings;
use vbo::surrogate::gp::Gp;
use vbo::surrogate::Surrogate;
use vbo::{Model, Optimizer, Scenario, SurrogateKind};

fn repo_scenario(name: &str) -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    Scenario::load(&path).expect("scenario")
}

/// `scenario`'s optimizer after its `trials` first trials (the objective's
/// own noise streams, as `vbo run` draws them).
fn run_for(scenario: &Scenario, trials: usize, seed: u64) -> Optimizer {
    let mut optimizer = Optimizer::new(scenario.settings().clone(), seed);
    for i in 0..trials {
        let s = optimizer.suggest().expect("suggest");
        let trial = scenario
            .objective()
            .evaluate(&s.theta, &mut stream(seed, i, Stream::Trial))
            .expect("trial");
        optimizer.observe(&s.theta, trial.cost).expect("observe");
    }
    optimizer
}

/// The optimizer of a Fig. 1 run after its `trials` first trials.
fn fig1_after(trials: usize, seed: u64) -> (Scenario, Optimizer) {
    let scenario = repo_scenario("fig1-synthetic-vbo.toml");
    let optimizer = run_for(&scenario, trials, seed);
    (scenario, optimizer)
}

/// Fig. 1 with an EI phase of 30 and no ε coin: every member past the
/// random phase is chosen by the model.
fn fig1_greedy_after(trials: usize, seed: u64) -> Optimizer {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join("fig1-synthetic-vbo.toml");
    let text = std::fs::read_to_string(path).expect("read").replace(
        "count = 10\nxi = 1.0\nepsilon = 0.25",
        "count = 30\nxi = 1.0\nepsilon = 0.0",
    );
    let scenario = Scenario::parse(&text, "greedy.toml").expect("scenario");
    run_for(&scenario, trials, seed)
}

#[test]
fn a_batch_of_one_with_nothing_pending_is_the_single_suggestion() {
    for trials in [3, 12, 16] {
        let (_, optimizer) = fig1_after(trials, 4);
        let batch = optimizer.suggest_batch(&[], 1).expect("batch");
        assert_eq!(batch.suggestions, vec![optimizer.suggest().expect("one")]);
    }
}

#[test]
fn random_members_are_the_trials_a_one_at_a_time_run_would_draw() {
    // In the random phase each member comes from its own trial's stream,
    // so a batch of 4 is trials 0-3 of a one-at-a-time run.
    let (_, fresh) = fig1_after(0, 9);
    let (_, four) = fig1_after(4, 9);
    let batch = fresh.suggest_batch(&[], 4).expect("batch");
    let sequential: Vec<Vec<f64>> = four.x().to_vec();
    let batched: Vec<Vec<f64>> = batch.suggestions.iter().map(|s| s.theta.clone()).collect();
    assert_eq!(batched, sequential);
    assert!(batch.suggestions.iter().all(|s| s.random));
    assert!(batch.model.is_none(), "no member needed a model");
}

#[test]
fn four_ei_suggestions_spread_inside_the_box_and_repeat_for_the_same_data() {
    let optimizer = fig1_greedy_after(25, 2);
    let batch = optimizer.suggest_batch(&[], 4).expect("batch");
    let again = optimizer.suggest_batch(&[], 4).expect("batch");
    assert_eq!(batch.suggestions, again.suggestions);
    let x: Vec<f64> = batch.suggestions.iter().map(|s| s.theta[0]).collect();
    assert!(batch
        .suggestions
        .iter()
        .all(|s| s.phase == "ei" && !s.random));
    assert!(x.iter().all(|v| (0.0..=1.0).contains(v)), "{x:?}");
    // Each member alone would maximize the same EI, at the loud minimum
    // near 0.75 (believing alone left them within 2e-5 of each other):
    // with the local penalties they are a hundredth of the box apart.
    for i in 0..4 {
        for j in 0..i {
            assert!((x[i] - x[j]).abs() > 0.01, "members {j} and {i}: {x:?}");
        }
    }
    // The first member is the single suggestion, and the model is the fit
    // to the real trials only.
    assert_eq!(batch.suggestions[0], optimizer.suggest().expect("one"));
    let model = batch.model.expect("a model chose them");
    assert_eq!(model.x().len(), 25);
}

#[test]
fn pending_policies_are_believed_like_members_of_the_same_batch() {
    // Asking for 2 with 2 pending, the pending ones being the first two
    // members of a batch of 4 from the same fit, gives members 3 and 4.
    let optimizer = fig1_greedy_after(25, 2);
    let four = optimizer.suggest_batch(&[], 4).expect("batch");
    let pending: Vec<Vec<f64>> = four.suggestions[..2]
        .iter()
        .map(|s| s.theta.clone())
        .collect();
    let rest = optimizer.suggest_batch(&pending, 2).expect("batch");
    // The fit differs (it is drawn from member 3's stream, not member 1's),
    // so compare where the acquisition landed, not bits.
    for (a, b) in rest.suggestions.iter().zip(&four.suggestions[2..]) {
        assert_eq!(a.phase, b.phase);
    }
    for s in &rest.suggestions {
        for p in &pending {
            assert!((s.theta[0] - p[0]).abs() > 1e-3, "{:?} vs {p:?}", s.theta);
        }
    }
}

/// A GP believing a pending policy at its predicted mean is the GP with
/// the same hyperparameters conditioned on one more trial with that cost
/// (built independently by `Gp::from_parts`); its mean is unchanged.
#[test]
fn the_believer_of_a_gp_is_the_gp_conditioned_on_the_fantasy() {
    let x: Vec<Vec<f64>> = (0..8).map(|i| vec![f64::from(i) / 7.0]).collect();
    let y: Vec<f64> = x.iter().map(|v| (6.0 * v[0]).sin()).collect();
    let names = vec!["x".to_owned()];
    let model = Model::fit(
        SurrogateKind::Gp,
        names,
        &[(0.0, 1.0)],
        Vec::new(),
        &x,
        &y,
        &FitSettings::default(),
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .expect("fit");
    let gp = model.gp().expect("a GP");
    let pending = vec![vec![0.37]];
    let believer = model.believer(&pending).expect("believer");
    let z = model.to_model_space(&pending[0]);
    let a = gp.predict(&z).latent_mean;
    let mut zx: Vec<Vec<f64>> = x.iter().map(|t| model.to_model_space(t)).collect();
    zx.push(z);
    let mut zy = gp.targets().to_vec();
    zy.push(a);
    let conditioned = Gp::from_parts(
        &zx,
        &zy,
        gp.kernel().clone(),
        gp.noise_variance(),
        gp.jitter(),
        *gp.priors(),
    )
    .expect("conditioned GP");
    for t in [0.0, 0.2, 0.35, 0.37, 0.4, 0.8, 1.0] {
        let b = believer.predict(&[t]);
        let c = conditioned.predict(&[t]);
        let base = gp.predict(&[t]);
        assert!((b.latent_var - c.latent_var).abs() < 1e-10, "at {t}");
        assert!((b.latent_mean - c.latent_mean).abs() < 1e-9, "at {t}");
        assert!((b.latent_mean - base.latent_mean).abs() < 1e-9, "at {t}");
        assert!(b.latent_var <= base.latent_var + 1e-12);
        assert_eq!(b.noise_log_mean, base.noise_log_mean);
    }
}

/// At a pending policy the VHGP believer's latent variance is one
/// observation's update of the base's, c² r / (c² + r) with the noise
/// r = exp(μ* − σ*²/2) the VHGP conditions on (plus its jitter); the noise process is the
/// base's.
#[test]
fn the_believer_of_a_vhgp_shrinks_the_latent_variance_by_one_trial() {
    let (_, optimizer) = fig1_after(14, 3);
    let model = optimizer.fit().expect("fit");
    let pending = vec![vec![0.62]];
    let believer = model.believer(&pending).expect("believer");
    let z = model.to_model_space(&pending[0]);
    let base = model.surrogate().predict(&z);
    // The jitter the VHGP factorized with sits on every diagonal entry.
    let jitter = model.vhgp().expect("a VHGP").jitter();
    let r = (base.noise_log_mean - 0.5 * base.noise_log_var).exp() + jitter;
    let expected = base.latent_var * r / (base.latent_var + r);
    let b = believer.predict(&z);
    assert!(
        (b.latent_var - expected).abs() < 1e-8 * base.latent_var.max(1e-3),
        "{} vs {expected}",
        b.latent_var
    );
    assert!((b.latent_mean - base.latent_mean).abs() < 1e-8);
    assert_eq!(
        (b.noise_log_mean, b.noise_log_var),
        (base.noise_log_mean, base.noise_log_var)
    );
    assert_eq!(believer.training_inputs().len(), 15);
}

/// The believer's gradient path (what the acquisition's SLSQP follows) is
/// its value path: on a 2-D VHGP with two pending policies,
/// `predict_with_gradient` returns `predict`'s values (to rounding) and gradients equal
/// to central differences of `predict`; its dimension and σ_f are the
/// base's. (A believer that answered its gradient from the base, or in 1-D
/// only, passed the 1-D value tests above.)
#[test]
fn the_believers_gradients_are_central_differences_of_its_predictions() {
    let model = vhgp_2d(7, |v| {
        3.0 * (4.0 * v[0]).sin() + 2.0 * v[1] * v[1] + 0.1 * (17.0 * v[0]).cos()
    });
    let base = model.surrogate();
    let believer = model
        .believer(&[vec![0.3, 0.6], vec![0.7, 0.2]])
        .expect("believer");
    assert_eq!(believer.dim(), 2);
    assert_eq!(believer.cost_signal_std(), base.cost_signal_std());
    assert!(
        (base.cost_signal_std() - 1.0).abs() > 1e-3,
        "σ_f happens to be 1"
    );
    let h = 1e-6;
    for z in [[0.31, 0.58], [0.5, 0.5], [0.68, 0.25], [0.1, 0.9]] {
        let p = believer.predict(&z);
        let (q, g) = believer.predict_with_gradient(&z);
        for (a, b) in [
            (p.latent_mean, q.latent_mean),
            (p.latent_var, q.latent_var),
            (p.noise_log_mean, q.noise_log_mean),
            (p.noise_log_var, q.noise_log_var),
        ] {
            assert!(
                (a - b).abs() <= 1e-9 * (1e-3 + a.abs()),
                "at {z:?}: {p:?} vs {q:?}"
            );
        }
        // Near a pending policy the believer's c*² is below the base's, so
        // a gradient taken from the base would be off.
        for d in 0..2 {
            let (mut up, mut down) = (z, z);
            up[d] += h;
            down[d] -= h;
            let (pu, pd) = (believer.predict(&up), believer.predict(&down));
            let fd_mean = (pu.latent_mean - pd.latent_mean) / (2.0 * h);
            let fd_var = (pu.latent_var - pd.latent_var) / (2.0 * h);
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * (1.0 + b.abs());
            assert!(
                close(g.latent_mean[d], fd_mean),
                "∂a*/∂z{d} at {z:?}: {} vs {fd_mean}",
                g.latent_mean[d]
            );
            assert!(
                close(g.latent_var[d], fd_var),
                "∂c*²/∂z{d} at {z:?}: {} vs {fd_var}",
                g.latent_var[d]
            );
        }
    }
    let near = believer.predict(&[0.3, 0.6]).latent_var;
    assert!(near < 0.9 * base.predict(&[0.3, 0.6]).latent_var);
}

/// A 2-D VHGP of `cost` at 14 seeded points of the unit square.
fn vhgp_2d(seed: u64, cost: impl Fn(&[f64]) -> f64) -> Model {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x: Vec<Vec<f64>> = (0..14)
        .map(|_| vec![rand::Rng::gen::<f64>(&mut rng), rand::Rng::gen(&mut rng)])
        .collect();
    let y: Vec<f64> = x.iter().map(|v| cost(v)).collect();
    Model::fit(
        SurrogateKind::Vhgp,
        vec!["a".to_owned(), "b".to_owned()],
        &[(0.0, 1.0), (0.0, 1.0)],
        Vec::new(),
        &x,
        &y,
        &FitSettings::default(),
        &mut ChaCha8Rng::seed_from_u64(seed + 1),
    )
    .expect("fit")
}

/// A sloped, curved cost (so the mean's gradient is far from zero and
/// varies).
fn sloped_2d_model() -> Model {
    vhgp_2d(11, |v| {
        4.0 * v[0] - 3.0 * v[1] * v[1] + (5.0 * v[0] * v[1]).sin()
    })
}

/// The pending balls of `acquisition::exclusions` against the formula of
/// `acquisition::penalty` computed here from predictions alone: M the
/// lowest mean at a real trial, L the largest ‖∂a*/∂z‖ by central
/// differences over the real trials and the pending policies, and
/// r_j = (|a*(z_j) − M| + c*(z_j)) / L.
#[test]
fn pending_balls_match_the_lipschitz_formula() {
    use vbo::acquisition::exclusions;
    let model = sloped_2d_model();
    let base = model.surrogate();
    let pending = vec![vec![0.2, 0.7], vec![0.85, 0.4], vec![0.5, 0.05]];
    let mean = |z: &[f64]| base.predict(z).latent_mean;
    let best = base
        .training_inputs()
        .iter()
        .map(|z| mean(z))
        .fold(f64::INFINITY, f64::min);
    let h = 1e-6;
    let slope = |z: &[f64]| -> f64 {
        (0..2)
            .map(|d| {
                let (mut up, mut down) = (z.to_vec(), z.to_vec());
                up[d] += h;
                down[d] -= h;
                ((mean(&up) - mean(&down)) / (2.0 * h)).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    };
    let lipschitz = base
        .training_inputs()
        .iter()
        .chain(&pending)
        .map(|z| slope(z))
        .fold(0.0, f64::max);
    assert!(lipschitz > 0.5, "the mean is sloped: L = {lipschitz}");
    let balls = exclusions(base, &pending);
    assert_eq!(balls.len(), pending.len());
    for (ball, z) in balls.iter().zip(&pending) {
        let p = base.predict(z);
        let expected = ((p.latent_mean - best).abs() + p.latent_var.sqrt()) / lipschitz;
        assert_eq!(&ball.centre, z);
        assert!(
            (ball.radius - expected).abs() <= 1e-5 * expected,
            "radius at {z:?}: {} vs {expected}",
            ball.radius
        );
    }
}

/// `Π_j φ_j(z)`, `φ_j(z) = d / (d^p + r_j^p)^{1/p}`, `d = ‖z − z_j‖`
/// (p = SHARPNESS), from the balls alone.
fn hand_penalty(balls: &[vbo::acquisition::Exclusion], z: &[f64]) -> f64 {
    balls
        .iter()
        .map(|b| {
            let d = b
                .centre
                .iter()
                .zip(z)
                .map(|(c, v)| (v - c).powi(2))
                .sum::<f64>()
                .sqrt();
            let p = vbo::acquisition::penalty::SHARPNESS;
            d / (d.powf(p) + b.radius.powf(p)).powf(1.0 / p)
        })
        .product()
}

/// EI with pending balls is EI times Π_j φ_j, φ_j(z) = d / (d^p + r^p)^{1/p}
/// (d = ‖z − z_j‖, p = SHARPNESS), computed here from the balls, and its
/// gradient is the central difference of that product.
#[test]
fn the_penalized_ei_is_ei_times_the_hand_computed_penalties() {
    use vbo::acquisition::{exclusions, Acquisition, Criterion, Exclusion, DEFAULT_NODES};
    let model = sloped_2d_model();
    let base = model.surrogate();
    let criterion = Criterion::VhgpEi {
        xi: 0.1,
        nodes: DEFAULT_NODES,
    };
    let balls: Vec<Exclusion> = exclusions(base, &[vec![0.3, 0.6], vec![0.7, 0.3]]);
    let plain = Acquisition::new(base, &criterion).expect("acquisition");
    let penalized = Acquisition::new(base, &criterion)
        .expect("acquisition")
        .excluding(balls.clone());
    let phi = |z: &[f64]| hand_penalty(&balls, z);
    let product = |z: &[f64]| plain.score(z).expect("EI") * phi(z);
    for z in [[0.32, 0.61], [0.5, 0.5], [0.69, 0.2], [0.1, 0.9]] {
        assert!(
            product(&z) > 0.0 && phi(&z) < 1.0,
            "at {z:?} the penalty bites"
        );
        let scored = penalized.score_with_gradient(&z).expect("penalized EI");
        assert_matches_at("EI", z, scored, product);
    }
}

/// `(value, gradient)` at `z` against `expected(z)` (to 1e-9 relative) and
/// its central differences (to 1e-4 relative, or 1e-3 of the value where
/// the slope is flat).
fn assert_matches_at(
    what: &str,
    z: [f64; 2],
    (value, gradient): (f64, Vec<f64>),
    expected: impl Fn(&[f64]) -> f64,
) {
    let e = expected(&z);
    assert!(
        (value - e).abs() <= 1e-9 * e,
        "{what} at {z:?}: {value} vs {e}"
    );
    let h = 1e-6;
    for d in 0..2 {
        let (mut up, mut down) = (z, z);
        up[d] += h;
        down[d] -= h;
        let fd = (expected(&up) - expected(&down)) / (2.0 * h);
        assert!(
            (gradient[d] - fd).abs() <= 1e-4 * fd.abs().max(1e-3 * value),
            "{what} ∂/∂z{d} at {z:?}: {} vs {fd}",
            gradient[d]
        );
    }
}

/// CB and the risk bound beside pending balls are `softplus(v) Π_j φ_j`,
/// `v` the bound itself (model costs are in units of the training costs'
/// std), computed here from the plain bound and the balls; the gradient is
/// the central difference of that product.
#[test]
fn the_penalized_bounds_are_softplus_times_the_hand_computed_penalties() {
    use vbo::acquisition::{exclusions, Acquisition, Criterion, Exclusion};
    let model = sloped_2d_model();
    let base = model.surrogate();
    let balls: Vec<Exclusion> = exclusions(base, &[vec![0.3, 0.6], vec![0.7, 0.3]]);
    let phi = |z: &[f64]| hand_penalty(&balls, z);
    let softplus = |v: f64| v.exp().ln_1p();
    for criterion in [
        Criterion::Cb { kappa: 1.5 },
        Criterion::Cb { kappa: -1.0 },
        Criterion::Risk {
            kappa: -2.0,
            ignorance: 1.0,
        },
    ] {
        let plain = Acquisition::new(base, &criterion).expect("acquisition");
        let penalized = Acquisition::new(base, &criterion)
            .expect("acquisition")
            .excluding(balls.clone());
        let product = |z: &[f64]| softplus(plain.score(z).expect("bound")) * phi(z);
        for z in [[0.32, 0.61], [0.5, 0.5], [0.69, 0.2], [0.1, 0.9]] {
            assert!(phi(&z) < 1.0, "at {z:?} the penalty bites");
            let scored = penalized.score_with_gradient(&z).expect("penalized");
            assert_matches_at(&format!("{criterion:?}"), z, scored, product);
        }
    }
}

/// A `cb` batch at κ = 1.5 spreads. Believing alone drew its members
/// together (the believer shrinks the std at a pending policy, which CB at
/// κ > 0 rewards: this batch's four members were within 0.001 of one
/// another); with the softplus and the local penalties they are more than
/// a hundredth of the box apart, and the batch is the same for the same
/// data.
#[test]
fn four_cb_suggestions_at_a_positive_kappa_spread() {
    let text = "name = \"cb-batch\"\n[objective]\nkind = \"two_minima\"\n\
        [[parameters]]\nname = \"x\"\nlow = 0.0\nhigh = 1.0\n[surrogate]\nkind = \"vhgp\"\n\
        [[phases]]\nkind = \"random\"\ncount = 12\n\
        [[phases]]\nkind = \"cb\"\ncount = 8\nkappa = 1.5\n";
    let scenario = Scenario::parse(text, "cb-batch.toml").expect("scenario");
    let optimizer = run_for(&scenario, 12, 2);
    let batch = optimizer.suggest_batch(&[], 4).expect("batch");
    let again = optimizer.suggest_batch(&[], 4).expect("batch");
    assert_eq!(batch.suggestions, again.suggestions);
    let x: Vec<f64> = batch.suggestions.iter().map(|s| s.theta[0]).collect();
    assert!(batch.suggestions.iter().all(|s| s.phase == "cb"), "{x:?}");
    assert_eq!(batch.suggestions[0], optimizer.suggest().expect("one"));
    println!("members: {x:?}");
    for i in 0..4 {
        for j in 0..i {
            assert!((x[i] - x[j]).abs() > 0.01, "members {j} and {i}: {x:?}");
        }
    }
}
