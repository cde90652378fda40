//! The uBot-5 balance-recovery simulation (issue #7, paper §IV.C): each
//! test pins a property the paper reports or physics demands, and fails
//! if the model is wrong.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vbo::sim::ubot::{
    run_episode, run_policy, run_traced, ArmPolicy, UbotEpisode, UbotError, UbotSettings,
};

/// A policy that recovers in at least 19 of 20 episodes at the default
/// settings (seeds 0..20): 1/20 failures, cost 5.60 ± 0.84 (eq. 21 at the
/// paper's weight 1/10; its recoveries cost 5.22-5.68).
const RECOVERS: [f64; 3] = [2.7, 2.7, 15.0];

/// A policy in the high-variance region: 9/20 failures (same seeds), its
/// recoveries cost about 4.1 and its falls about 8.
const GAMBLES: [f64; 3] = [6.0, 6.0, 15.0];

/// The weakest arm motion of the box (every joint's power decays fastest):
/// 18/20 failures at 6.7-7.0, the 2 recoveries at 2.5 (same seeds).
const WEAKEST: [f64; 3] = [15.0, 15.0, 15.0];

fn episodes(policy: &ArmPolicy, n: u64) -> Vec<UbotEpisode> {
    let s = UbotSettings::default();
    (0..n)
        .map(|seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            run_policy(&s, policy, &mut rng).unwrap()
        })
        .collect()
}

/// Base pitch (rad, forward positive) from a [w, x, y, z] quaternion: the
/// body z axis's x and z components are 2(xz + wy) and 1 − 2(x² + y²).
fn pitch_of(q: [f64; 4]) -> f64 {
    let [w, x, y, z] = q;
    (2.0 * (x * z + w * y)).atan2(1.0 - 2.0 * (x * x + y * y))
}

#[test]
fn lqr_alone_holds_upright_for_10_s_from_a_2_degree_tilt() {
    let s = UbotSettings {
        impact: false,
        horizon: 10.0,
        initial_tilt: 2f64.to_radians(),
        ..UbotSettings::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (ep, trace) = run_traced(&s, &ArmPolicy::Fixed, &mut rng, 0.05).unwrap();
    assert!(!ep.failed, "{:?}", ep.failure);
    let base = trace.bodies.iter().position(|b| b.name == "base").unwrap();
    let err: Vec<(f64, f64)> = trace
        .frames
        .iter()
        .map(|f| {
            (
                f.time,
                (pitch_of(f.poses[base].quaternion) - ep.balance_pitch).abs(),
            )
        })
        .collect();
    let last = err.last().unwrap().0;
    assert!(last >= 10.0 - 1e-6, "ran {last} s");
    let window = |a: f64, b: f64| {
        err.iter()
            .filter(|(t, _)| *t >= a && *t < b)
            .map(|(_, e)| *e)
            .fold(0.0, f64::max)
    };
    let start = err[0].1;
    assert!((start - 2f64.to_radians()).abs() < 1e-9, "{start}");
    let late = window(8.0, 10.01);
    // Decay: the last 2 s stay within a tenth of the initial error (the
    // residue is the IMU noise, σ = 0.003 rad, filtered by the loop).
    assert!(late < 0.1 * start, "late error {late} vs initial {start}");
    assert!(
        window(0.0, 10.01) < 4.0 * start,
        "overshoot {}",
        window(0.0, 10.01)
    );
}

#[test]
fn fixed_arms_fail_against_the_impact() {
    let eps = episodes(&ArmPolicy::Fixed, 20);
    let fails = eps.iter().filter(|e| e.failed).count();
    assert!(fails >= 18, "fixed arms failed {fails}/20");
    for e in &eps {
        let p = e.impact_momentum.unwrap();
        assert!((5.0..15.0).contains(&p), "impact momentum {p}");
        // "impact force approximately equal to the robot's total mass in
        // earth gravity" (186 N).
        assert!(
            (120.0..300.0).contains(&e.peak_impact_force),
            "{}",
            e.peak_impact_force
        );
    }
}

#[test]
fn a_policy_recovers_reliably_and_another_gambles() {
    let recover = episodes(&ArmPolicy::from_theta(&RECOVERS).unwrap(), 20);
    let ok = recover.iter().filter(|e| !e.failed).count();
    assert!(ok >= 19, "{RECOVERS:?} recovered {ok}/20");
    let gamble = episodes(&ArmPolicy::from_theta(&GAMBLES).unwrap(), 20);
    let fails = gamble.iter().filter(|e| e.failed).count();
    assert!((6..=14).contains(&fails), "{GAMBLES:?} failed {fails}/20");
    // Eq. 21: a failed episode costs h = 5 plus its energy.
    for e in recover.iter().chain(&gamble) {
        let h = if e.failed { 5.0 } else { 0.0 };
        assert!((e.cost - (h + 0.1 * e.energy)).abs() < 1e-12);
    }
}

/// No free energy: the arm motors' ∫Σ|I V| dt is at least the mechanical
/// work ∫Σ τ q̇ dt the simulation says they did on the arms, for a strong
/// policy (motors near stall, much copper loss), a fast one and fixed arms
/// (held by their gears: no current, no work).
#[test]
fn electrical_energy_covers_mechanical_work() {
    let s = UbotSettings::default();
    for (i, policy) in [
        ArmPolicy::from_theta(&[1.0, 1.0, 1.0]).unwrap(),
        ArmPolicy::from_theta(&[15.0, 4.0, 2.0]).unwrap(),
        ArmPolicy::Fixed,
    ]
    .iter()
    .enumerate()
    {
        let mut rng = ChaCha8Rng::seed_from_u64(40 + i as u64);
        let e = run_policy(&s, policy, &mut rng).unwrap();
        assert!(e.energy >= 0.0 && e.energy.is_finite());
        assert!(
            e.energy >= e.mechanical_work,
            "{policy:?}: energy {} < work {}",
            e.energy,
            e.mechanical_work
        );
        if i == 0 {
            // The strong policy really does work on the arms.
            assert!(e.mechanical_work > 1.0, "{}", e.mechanical_work);
        }
    }
}

/// The holding behaviour of geared arm joints. Hand computation from the
/// robot's and the shoulder motor's documented constants (not from the
/// code): at the nominal pitch q = −1.1 rad and elbow −0.8 rad the upper
/// arm (1.0 kg, centre 0.11 m from the shoulder) and forearm (0.9 kg,
/// centre 0.11 m past the elbow at 0.22 m) load each shoulder with
/// τ = 9.81 (1.0 · 0.11 sin 1.1 + 0.9 (0.22 sin 1.1 + 0.11 sin 1.9))
/// ≈ 3.6 N m. A motor holding that by current (k = 24 mN m/A, G = 100,
/// η = 0.7, R = 2.0 Ω) needs I = τ / (η k G) ≈ 2.15 A and dissipates
/// I² R ≈ 9.2 W: both shoulders over 3.5 s, about 65 J. Through the
/// non-backdrivable gear the hold servo sees no error and draws nothing.
#[test]
fn a_held_arm_draws_what_the_motor_equations_say() {
    let lever_upper = 0.11 * 1.1f64.sin();
    let lever_fore = 0.22 * 1.1f64.sin() + 0.11 * 1.9f64.sin();
    let torque = 9.81 * (1.0 * lever_upper + 0.9 * lever_fore);
    assert!((torque - 3.6).abs() < 0.05, "{torque}");
    let current = torque / (0.7 * 0.024 * 100.0);
    let direct_drive_energy = 2.0 * current * current * 2.0 * 3.5;
    assert!(
        (direct_drive_energy - 65.0).abs() < 2.0,
        "{direct_drive_energy}"
    );
    let s = UbotSettings {
        impact: false,
        ..UbotSettings::default()
    };
    for seed in 0..3 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let e = run_policy(&s, &ArmPolicy::Fixed, &mut rng).unwrap();
        assert!(!e.failed);
        assert!(
            e.energy < 0.01 * direct_drive_energy,
            "holding drew {} J, a direct drive {direct_drive_energy} J",
            e.energy
        );
    }
}

/// The reduced claim of Fig. 6 at the paper's weight 1/10: a reliably
/// recovering arm motion costs less on average than the weakest motion of
/// the box, which mostly falls, and each of its recoveries costs less than
/// each fall of the weakest motion (h = 5 plus the energy spent before the
/// fall).
#[test]
fn a_recovery_costs_less_than_a_fall_at_the_papers_weight() {
    assert_eq!(UbotSettings::default().energy_weight, 0.1);
    let recover = episodes(&ArmPolicy::from_theta(&RECOVERS).unwrap(), 20);
    let weakest = episodes(&ArmPolicy::from_theta(&WEAKEST).unwrap(), 20);
    let falls: Vec<f64> = weakest
        .iter()
        .filter(|e| e.failed)
        .map(|e| e.cost)
        .collect();
    assert!(falls.len() >= 16, "{WEAKEST:?} fell {}/20", falls.len());
    let mean = |v: &[UbotEpisode]| v.iter().map(|e| e.cost).sum::<f64>() / v.len() as f64;
    assert!(
        mean(&recover) < mean(&weakest),
        "{RECOVERS:?} {} vs {WEAKEST:?} {}",
        mean(&recover),
        mean(&weakest)
    );
    let cheapest_fall = falls.iter().copied().fold(f64::INFINITY, f64::min);
    for e in recover.iter().filter(|e| !e.failed) {
        assert!(e.cost < cheapest_fall, "{} vs {cheapest_fall}", e.cost);
    }
}

#[test]
fn same_seed_same_cost_bit_for_bit() {
    let s = UbotSettings::default();
    let run = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        run_episode(&s, &[3.0, 5.0, 9.0], &mut rng).unwrap()
    };
    let (a, b, c) = (run(7), run(7), run(8));
    assert_eq!(a.cost.to_bits(), b.cost.to_bits());
    assert_eq!(a.energy.to_bits(), b.energy.to_bits());
    assert_ne!(a.cost.to_bits(), c.cost.to_bits());
}

/// The default step (1 ms) against half of it on 5 policies across the box:
/// costs within 2%. Sensor noise is off so both runs see the same
/// disturbance (the noise is drawn per step).
#[test]
fn half_step_changes_costs_by_under_2_percent() {
    let base = UbotSettings {
        pitch_noise: 0.0,
        rate_noise: 0.0,
        ..UbotSettings::default()
    };
    let half = UbotSettings {
        dt: base.dt / 2.0,
        ..base.clone()
    };
    for theta in [
        [2.7, 2.7, 15.0],
        [1.0, 1.0, 1.0],
        [4.0, 8.0, 3.0],
        [15.0, 15.0, 15.0],
        [6.0, 6.0, 15.0],
    ] {
        let cost = |s: &UbotSettings| {
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            run_episode(s, &theta, &mut rng).unwrap()
        };
        let (a, b) = (cost(&base), cost(&half));
        assert_eq!(a.failed, b.failed, "{theta:?}: failure flips with the step");
        let rel = (a.cost - b.cost).abs() / b.cost.abs();
        assert!(
            rel < 0.02,
            "{theta:?}: cost {} at 1 ms vs {} at 0.5 ms",
            a.cost,
            b.cost
        );
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let s = UbotSettings::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    for theta in [
        vec![1.0, 2.0],
        vec![0.5, 2.0, 3.0],
        vec![1.0, f64::NAN, 3.0],
    ] {
        assert!(matches!(
            run_episode(&s, &theta, &mut rng),
            Err(UbotError::PolicyLength { .. } | UbotError::PolicyOutOfBox { .. })
        ));
    }
    let bad = UbotSettings {
        dt: -1.0,
        ..UbotSettings::default()
    };
    assert!(matches!(
        run_episode(&bad, &[2.0; 3], &mut rng),
        Err(UbotError::Setting { key: "dt", .. })
    ));
    let parsed: Result<UbotSettings, _> = toml::from_str("horizon = 2.0\nwheel_torque = 3.0\n");
    assert!(parsed.unwrap_err().to_string().contains("wheel_torque"));
    let parsed: UbotSettings = toml::from_str("horizon = 2.0").unwrap();
    assert_eq!(parsed.horizon, 2.0);
    assert_eq!(parsed.dt, UbotSettings::default().dt);
}

/// Values that would drive ODE into overflow or an internal abort (a
/// gravity of 1e300, a stiffness of 1e-300, a motor of 1e300 V) are refused
/// before any world is built, by a message that names the key.
#[test]
fn physically_absurd_settings_are_refused_naming_the_key() {
    let d = UbotSettings::default();
    let cases: Vec<(&str, UbotSettings)> = vec![
        (
            "gravity",
            UbotSettings {
                gravity: 1e300,
                ..d.clone()
            },
        ),
        (
            "gravity",
            UbotSettings {
                gravity: 1e-300,
                ..d.clone()
            },
        ),
        (
            "impact_pad_stiffness",
            UbotSettings {
                impact_pad_stiffness: 1e-300,
                ..d.clone()
            },
        ),
        (
            "horizon",
            UbotSettings {
                horizon: 1e300,
                ..d.clone()
            },
        ),
        (
            "tire_mu",
            UbotSettings {
                tire_mu: f64::NAN,
                ..d.clone()
            },
        ),
        (
            "hinge_friction",
            UbotSettings {
                hinge_friction: 1e300,
                ..d.clone()
            },
        ),
        (
            "lqr_state_weights[2]",
            UbotSettings {
                lqr_state_weights: [400.0, 4.0, -1.0, 0.04],
                ..d.clone()
            },
        ),
        (
            "impact_momentum_mean",
            UbotSettings {
                impact_momentum_mean: 1e300,
                ..d.clone()
            },
        ),
        (
            "initial_tilt",
            UbotSettings {
                initial_tilt: 0.7,
                ..d.clone()
            },
        ),
        (
            "shoulder_motor.supply_voltage",
            UbotSettings {
                shoulder_motor: vbo::sim::ubot::DcMotor {
                    supply_voltage: 1e300,
                    ..d.shoulder_motor
                },
                ..d.clone()
            },
        ),
    ];
    for (key, s) in cases {
        let err = s.check().unwrap_err();
        assert!(
            matches!(err, UbotError::Setting { key: k, .. } if k == key),
            "{key}: {err:?}"
        );
        let message = err.to_string();
        assert!(message.contains(key), "{message}");
        assert!(
            !message.contains("000000000000"),
            "a 300-digit number: {message}"
        );
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert!(run_episode(&s, &[2.0; 3], &mut rng).is_err());
    }
    assert!(d.check().is_ok());
}

/// The setting `key` of `s`, by its TOML key (as `UbotError::Setting`
/// names it).
fn setting<'s>(s: &'s mut UbotSettings, key: &str) -> &'s mut f64 {
    if let Some((motor, field)) = key.split_once('.') {
        let m = match motor {
            "wheel_motor" => &mut s.wheel_motor,
            "shoulder_motor" => &mut s.shoulder_motor,
            "lateral_motor" => &mut s.lateral_motor,
            "elbow_motor" => &mut s.elbow_motor,
            _ => panic!("no motor {motor}"),
        };
        return match field {
            "supply_voltage" => &mut m.supply_voltage,
            "torque_constant" => &mut m.torque_constant,
            "resistance" => &mut m.resistance,
            "gear_ratio" => &mut m.gear_ratio,
            "efficiency" => &mut m.efficiency,
            _ => panic!("no motor field {field}"),
        };
    }
    if let Some(i) = key
        .strip_prefix("lqr_state_weights[")
        .and_then(|rest| rest.strip_suffix(']'))
    {
        return &mut s.lqr_state_weights[i.parse::<usize>().expect("index")];
    }
    match key {
        "dt" => &mut s.dt,
        "horizon" => &mut s.horizon,
        "failure_cost" => &mut s.failure_cost,
        "energy_weight" => &mut s.energy_weight,
        "failure_tilt" => &mut s.failure_tilt,
        "impact_momentum_mean" => &mut s.impact_momentum_mean,
        "impact_momentum_std" => &mut s.impact_momentum_std,
        "impact_pad_stiffness" => &mut s.impact_pad_stiffness,
        "impact_pad_damping" => &mut s.impact_pad_damping,
        "arm_spread" => &mut s.arm_spread,
        "hinge_friction" => &mut s.hinge_friction,
        "friction_spread" => &mut s.friction_spread,
        "wheel_friction" => &mut s.wheel_friction,
        "wheel_backlash" => &mut s.wheel_backlash,
        "tire_mu" => &mut s.tire_mu,
        "tire_slip" => &mut s.tire_slip,
        "pitch_noise" => &mut s.pitch_noise,
        "rate_noise" => &mut s.rate_noise,
        "hold_gain" => &mut s.hold_gain,
        "hold_damping" => &mut s.hold_damping,
        "retract_gain" => &mut s.retract_gain,
        "retract_damping" => &mut s.retract_damping,
        "lqr_torque_weight" => &mut s.lqr_torque_weight,
        "yaw_damping" => &mut s.yaw_damping,
        "gravity" => &mut s.gravity,
        _ => panic!("no setting {key}"),
    }
}

/// Every range-checked setting by its TOML key, the motors' last.
fn ranged() -> Vec<String> {
    let motors = [
        "wheel_motor",
        "shoulder_motor",
        "lateral_motor",
        "elbow_motor",
    ];
    let fields = [
        "supply_voltage",
        "torque_constant",
        "resistance",
        "gear_ratio",
        "efficiency",
    ];
    let motor_keys = motors
        .iter()
        .flat_map(|m| fields.iter().map(move |f| format!("{m}.{f}")));
    SCALARS
        .iter()
        .map(|k| k.to_string())
        .chain(motor_keys)
        .collect()
}

/// The range-checked settings that are plain numbers.
const SCALARS: [&str; 29] = [
    "dt",
    "horizon",
    "failure_cost",
    "energy_weight",
    "failure_tilt",
    "impact_momentum_mean",
    "impact_momentum_std",
    "impact_pad_stiffness",
    "impact_pad_damping",
    "arm_spread",
    "hinge_friction",
    "friction_spread",
    "wheel_friction",
    "wheel_backlash",
    "tire_mu",
    "tire_slip",
    "pitch_noise",
    "rate_noise",
    "hold_gain",
    "hold_damping",
    "retract_gain",
    "retract_damping",
    "lqr_state_weights[0]",
    "lqr_state_weights[1]",
    "lqr_state_weights[2]",
    "lqr_state_weights[3]",
    "lqr_torque_weight",
    "yaw_damping",
    "gravity",
];

/// Issue #18 item 8: no setting that passes validation reaches an ODE
/// abort. Every setting is put far outside its range; the check then names
/// them one by one with their ranges (so the test follows the code's
/// ranges, not a copy), and an episode runs at each end of each range, the
/// other settings at their defaults: it returns an episode with a finite
/// cost or an error, instead of killing the process.
#[test]
fn every_setting_at_either_end_of_its_range_runs_or_errs_but_never_aborts() {
    let defaults = UbotSettings::default();
    let mut probe = defaults.clone();
    let keys = ranged();
    for key in &keys {
        *setting(&mut probe, key) = 1e300;
    }
    let mut ranges = Vec::new();
    loop {
        match probe.check() {
            Ok(()) => break,
            Err(UbotError::Setting {
                key,
                rule: vbo::sim::ubot::Rule::Range { low, high, .. },
                ..
            }) => {
                *setting(&mut probe, key) = *setting(&mut defaults.clone(), key);
                ranges.push((key, low, high));
            }
            Err(e) => panic!("{e}"),
        }
    }
    assert_eq!(ranges.len(), keys.len(), "{ranges:?}");
    for (key, low, high) in ranges {
        for end in [low, high] {
            let mut s = defaults.clone();
            // A short horizon keeps the slow end (dt = 1e-5 s) quick,
            // except where the horizon itself is probed.
            if key != "horizon" {
                s.horizon = 0.5;
            }
            *setting(&mut s, key) = end;
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            if let Ok(e) = run_episode(&s, &[8.0, 9.0, 4.0], &mut rng) {
                assert!(e.cost.is_finite(), "{key} = {end:?}: cost {}", e.cost);
            }
        }
    }
}

/// The contact layer on its own: a ball dropped on the floor comes to rest
/// with its centre one radius up, sunk by the spring's static deflection
/// m g / k (the independent value), and collisions run from two threads
/// at once (under the process-wide lock) without corrupting each other.
#[test]
fn a_ball_settles_on_the_floor_at_its_radius() {
    use vbo::sim::collision::{ContactWorld, Shape, Surface};
    use vbo::sim::ode::{MassProperties, World};
    let drop = || {
        let mut cw = ContactWorld::new(World::new(9.81).unwrap()).unwrap();
        let floor = cw
            .add_geom(
                Shape::Plane {
                    normal: [0.0, 0.0, 1.0],
                    d: 0.0,
                },
                None,
                [0.0; 3],
            )
            .unwrap();
        let body = cw
            .world_mut()
            .add_body(MassProperties::cuboid(2.0, [0.2; 3]), [0.0, 0.0, 0.5])
            .unwrap();
        let ball = cw
            .add_geom(Shape::Sphere { radius: 0.1 }, Some(body), [0.0; 3])
            .unwrap();
        let surface = Surface {
            mu: 0.5,
            stiffness: 2.0e4,
            damping: 300.0,
            slip: 0.0,
        };
        for _ in 0..3000 {
            for c in cw.collide(ball, floor) {
                cw.add_contact(&c, &surface, 0.001).unwrap();
            }
            cw.world_mut().step(0.001).unwrap();
            cw.clear_contacts();
        }
        cw.world().position(body)[2]
    };
    let other = std::thread::spawn(drop);
    let z = drop();
    let z_other = other.join().unwrap();
    let expect = 0.1 - 2.0 * 9.81 / 2.0e4;
    assert!((z - expect).abs() < 1e-4, "rests at {z}, expected {expect}");
    assert_eq!(z.to_bits(), z_other.to_bits());
}
