//! The flat-fit guard (`[surrogate] flat_fit`): on the Fig. 1 data of
//! seed 4, where the paper's fit explains everything as noise (STUDY.md),
//! the guard finds the structured optimum nearly as good and, when asked,
//! takes it.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vbo::surrogate::fit::{
    self, FitSettings, FlatAlternative, FlatFit, FLAT_EXPLAINED, NEARLY_AS_GOOD,
};
use vbo::surrogate::model::{Model, SurrogateKind};

/// The 20 trials of `vbo run scenarios/fig1-synthetic-vbo.toml --seed 4`:
/// 14 in the loud right half, where EI kept sampling.
const SEED4: [(f64, f64); 20] = [
    (0.7262862070899089, 0.8439142714389303),
    (0.7368937424207277, -0.05272456870409048),
    (0.6886505907478567, 0.3121533455989835),
    (0.014235691030913156, 1.412622553998415),
    (0.8658445514127194, 1.9645937904415698),
    (0.8962254154689591, 1.6442775111011332),
    (0.4399722164663228, 0.902768090394219),
    (0.4792728897734282, 0.9782457704414791),
    (0.19208100169518294, 0.7069889608561971),
    (0.938329783521227, 0.6419463421888338),
    (0.9962377346880318, 1.5906138888793466),
    (0.005414485259959578, 1.4427184769495847),
    (0.6841024313237276, 0.9076923863447455),
    (0.6791128173769067, 0.26955554365671774),
    (0.6826733911912393, 1.0203753219660052),
    (0.6788191150367533, 0.4639000053280667),
    (0.6834492687470454, 1.9551097671962085),
    (0.9999999999999997, 0.5983768679199312),
    (0.9999999999999994, 1.5967673874772634),
    (0.2322197897825865, 0.5434516755346505),
];

fn fitted(flat_fit: FlatFit) -> Model {
    let x: Vec<Vec<f64>> = SEED4.iter().map(|&(x, _)| vec![x]).collect();
    let y: Vec<f64> = SEED4.iter().map(|&(_, y)| y).collect();
    let settings = FitSettings {
        flat_fit,
        ..FitSettings::default()
    };
    Model::fit(
        SurrogateKind::Vhgp,
        vec!["x".into()],
        &[(0.0, 1.0)],
        Vec::new(),
        &x,
        &y,
        &settings,
        &mut ChaCha8Rng::seed_from_u64(0),
    )
    .expect("fits")
}

/// var(mean at the trials) / var(costs), from the model's predictions in
/// cost units (the standardization cancels in the ratio).
fn explained_in_cost_units(model: &Model) -> f64 {
    let mean: Vec<f64> = SEED4
        .iter()
        .map(|&(x, _)| model.predict(&[x]).mean)
        .collect();
    let y: Vec<f64> = SEED4.iter().map(|&(_, y)| y).collect();
    let var = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (v.len() - 1) as f64
    };
    var(&mean) / var(&y)
}

#[test]
fn explained_is_the_variance_ratio() {
    // var([1, 3]) = 1 and var([0, 4]) = 4 (population variances).
    assert!((fit::explained(&[1.0, 3.0], &[0.0, 4.0]) - 0.25).abs() < 1e-15);
    assert_eq!(fit::explained(&[1.0, 2.0], &[5.0, 5.0]), 0.0);
}

#[test]
fn the_paper_fit_is_flat_and_the_guard_reports_the_structured_optimum() {
    let kept = fitted(FlatFit::Keep);
    let flat = kept
        .flat_alternative()
        .expect("a flat fit with an alternative");
    assert!(!flat.preferred);
    let explained = explained_in_cost_units(&kept);
    assert!(
        explained < FLAT_EXPLAINED,
        "the kept fit explains {explained}"
    );
    assert!((flat.flat_explained - explained).abs() < 1e-9);
    assert!(flat.structured_explained >= FLAT_EXPLAINED);
    assert!(
        flat.gap >= 0.0 && flat.gap <= NEARLY_AS_GOOD,
        "gap {}",
        flat.gap
    );
}

#[test]
fn prefer_structure_takes_an_optimum_within_one_nat_that_explains_the_mean() {
    let kept = fitted(FlatFit::Keep);
    let taken = fitted(FlatFit::PreferStructure);
    let flat = taken.flat_alternative().expect("reported");
    assert!(flat.preferred);
    let explained = explained_in_cost_units(&taken);
    assert!(explained >= FLAT_EXPLAINED, "explains {explained}");
    assert!((flat.structured_explained - explained).abs() < 1e-9);
    // The gap the guard reports is the difference of the two models' F̂,
    // each recomputed from its parameters.
    let f = |m: &Model| m.vhgp().expect("a VHGP").bound_with_priors();
    let gap = f(&kept) - f(&taken);
    assert!((gap - flat.gap).abs() < 1e-6, "{gap} vs {}", flat.gap);
    // With structure, the model tells the quiet left basin (x ≈ 0.2) from
    // the loud right one (x ≈ 0.7): its noise std there is lower.
    let noise = |x: f64| taken.predict(&[x]).noise_std();
    assert!(noise(0.2) < noise(0.7), "{} vs {}", noise(0.2), noise(0.7));
}

#[test]
fn a_structured_fit_carries_no_flat_note() {
    // A clear sine with little noise: the best optimum has structure.
    let x: Vec<Vec<f64>> = (0..20).map(|i| vec![i as f64 / 19.0]).collect();
    let y: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, z)| (6.0 * z[0]).sin() + 0.05 * ((i * 7 % 5) as f64 - 2.0))
        .collect();
    let model = Model::fit(
        SurrogateKind::Vhgp,
        vec!["x".into()],
        &[(0.0, 1.0)],
        Vec::new(),
        &x,
        &y,
        &FitSettings {
            flat_fit: FlatFit::PreferStructure,
            ..FitSettings::default()
        },
        &mut ChaCha8Rng::seed_from_u64(0),
    )
    .expect("fits");
    assert_eq!(model.flat_alternative(), None);
    assert!(model.vhgp().expect("a VHGP").explained() > 0.9);
}

/// `FlatFit::name` is the scenario's spelling: each name reads back (as a
/// scenario's `flat_fit` value) as its own variant.
#[test]
fn each_flat_fit_name_reads_back_as_its_variant() {
    for (variant, spelling) in [
        (FlatFit::Keep, "keep"),
        (FlatFit::PreferStructure, "prefer_structure"),
    ] {
        assert_eq!(variant.name(), spelling);
        let read: FlatFit =
            serde_json::from_str(&format!("\"{}\"", variant.name())).expect("a known spelling");
        assert_eq!(read, variant);
    }
}

/// The warning a flat fit prints names both fractions, the gap and what
/// the fit did.
#[test]
fn the_flat_fit_warning_says_what_it_found_and_did() {
    let mut alternative = fit::FlatAlternative {
        flat_explained: 0.004,
        structured_explained: 0.37,
        gap: 0.42,
        preferred: false,
    };
    let kept = alternative.to_string();
    for part in [
        "0.4%",
        "37.0%",
        "0.42 nats",
        "kept the flat one",
        "prefer_structure",
    ] {
        assert!(kept.contains(part), "{part:?} missing from {kept:?}");
    }
    alternative.preferred = true;
    let taken = alternative.to_string();
    assert!(taken.contains("took the structured one"), "{taken}");
    assert!(!taken.contains("kept the flat one"), "{taken}");
}

/// `fit::explained` is var(mean) / var(y), by hand on uncentred values
/// (model-space costs are centred, which hides a wrong mean), and 0 for
/// constant costs.
#[test]
fn explained_is_the_ratio_of_the_two_variances() {
    // var([2, 3, 4]) = 2/3, var([1, 3, 5]) = 8/3.
    assert!((fit::explained(&[2.0, 3.0, 4.0], &[1.0, 3.0, 5.0]) - 0.25).abs() < 1e-12);
    assert!((fit::explained(&[11.0, 13.0], &[10.0, 14.0]) - 0.25).abs() < 1e-12);
    assert_eq!(fit::explained(&[1.0, 2.0], &[3.0, 3.0]), 0.0);
}

/// The scenario's `flat_fit` reaches the optimizer's fit: the final model of
/// `vbo run scenarios/fig1-synthetic-vbo.toml --seed 4` (its 20 trials told
/// to an optimizer of that scenario) is flat, and only `prefer_structure`
/// takes the structured optimum.
#[test]
fn the_scenarios_flat_fit_reaches_the_optimizer() {
    let text = std::fs::read_to_string("scenarios/fig1-synthetic-vbo.toml").expect("reads");
    for (setting, preferred) in [("keep", false), ("prefer_structure", true)] {
        let with = text.replace(
            "priors = \"default\"",
            &format!("priors = \"default\"\nflat_fit = \"{setting}\""),
        );
        let scenario = vbo::Scenario::parse(&with, "fig1.toml").expect("scenario");
        let mut optimizer = vbo::Optimizer::new(scenario.settings().clone(), 4);
        for &(x, y) in &SEED4 {
            optimizer.observe(&[x], y).expect("observes");
        }
        let model = optimizer.fit().expect("fits");
        let flat = model.flat_alternative().expect("a flat best fit");
        assert_eq!(flat.preferred, preferred, "{setting}");
    }
}

/// An alternative that polishing moved back below [`FLAT_EXPLAINED`] is
/// flat too: the fit offers nothing rather than a "structured" optimum
/// that explains nothing. No data set in the suite makes polishing do that
/// (on seed 4 the alternative explains far more), so the rule is checked
/// on its own, on both sides of the threshold.
#[test]
fn an_alternative_polished_back_to_flat_is_not_offered() {
    assert_eq!(
        FlatAlternative::offered(0.001, 0.5 * FLAT_EXPLAINED, 0.3, true),
        None
    );
    assert_eq!(
        FlatAlternative::offered(0.001, FLAT_EXPLAINED, 0.3, false),
        Some(FlatAlternative {
            flat_explained: 0.001,
            structured_explained: FLAT_EXPLAINED,
            gap: 0.3,
            preferred: false,
        })
    );
    let clear = FlatAlternative::offered(0.001, 0.4, 0.3, true);
    assert_eq!(
        clear.map(|a| (a.structured_explained, a.preferred)),
        Some((0.4, true))
    );
}
