//! The ODE wrappers: free fall against the closed form, and no leaks.

use vbo::sim::ode::{MassProperties, World};

/// ODE's `dWorldStep` is semi-implicit Euler: v_{k+1} = v_k − g h,
/// z_{k+1} = z_k + h v_{k+1}, so after n steps z = −g h² n(n+1)/2 exactly,
/// i.e. ½ g t² (1 + h/t). The test accounts for that known error and checks
/// both the discrete formula and the continuous one.
#[test]
fn a_dropped_body_falls_half_g_t_squared() {
    let g = 9.81;
    let h = 1e-3;
    let n = 1000;
    let mut world = World::new(g).expect("ODE initializes");
    let body = world
        .add_body(
            MassProperties::cuboid(2.0, [0.1, 0.2, 0.3]),
            [0.0, 0.0, 0.0],
        )
        .expect("body");
    for _ in 0..n {
        world.step(h).expect("step");
    }
    let t = h * n as f64;
    let fallen = -world.position(body)[2];
    let discrete = g * h * h * (n * (n + 1)) as f64 / 2.0;
    assert!(
        ((fallen - discrete) / discrete).abs() < 1e-6,
        "{fallen} vs {discrete}"
    );
    let continuous = 0.5 * g * t * t * (1.0 + h / t);
    assert!(((fallen - continuous) / continuous).abs() < 1e-6);
    // And the integrator's error itself is what we said: h/t relative.
    let exact = 0.5 * g * t * t;
    assert!(((fallen - exact) / exact - h / t).abs() < 1e-6);
    let v = world.linear_velocity(body);
    assert!((v[2] + g * t).abs() < 1e-9, "{v:?}");
}

fn resident_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn churn(worlds: usize) {
    for _ in 0..worlds {
        let mut world = World::new(9.81).expect("world");
        let a = world
            .add_body(MassProperties::point(1.0), [0.0, 0.0, -1.0])
            .expect("body");
        let b = world
            .add_body(MassProperties::point(1.0), [0.0, 0.0, -2.0])
            .expect("body");
        world
            .add_hinge(a, None, [0.0; 3], [0.0, 1.0, 0.0])
            .expect("hinge");
        world
            .add_hinge(b, Some(a), [0.0, 0.0, -1.0], [0.0, 1.0, 0.0])
            .expect("hinge");
        world.step(1e-3).expect("step");
    }
}

#[test]
fn ten_thousand_worlds_leave_memory_flat() {
    churn(1000); // warm up allocator pools
    let before = resident_kib().expect("/proc/self/status is readable");
    churn(10_000);
    let after = resident_kib().expect("/proc/self/status is readable");
    // A leaked world with two bodies and two joints is several KiB; 10,000
    // of them would add tens of MiB.
    assert!(
        after <= before + 2048,
        "RSS grew from {before} KiB to {after} KiB"
    );
}

#[test]
fn a_hinged_body_stays_at_its_radius() {
    let mut world = World::new(9.81).expect("world");
    let bob = world
        .add_body(MassProperties::point(1.0), [1.0, 0.0, 0.0])
        .expect("body");
    let hinge = world
        .add_hinge(bob, None, [0.0; 3], [0.0, 1.0, 0.0])
        .expect("hinge");
    for _ in 0..2000 {
        world.add_hinge_torque(hinge, 0.5);
        world.step(1e-3).expect("step");
    }
    let p = world.position(bob);
    let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    assert!((r - 1.0).abs() < 1e-3, "radius {r}");
    let (angle, _) = world.hinge_angle(hinge);
    assert!(angle.abs() > 0.1, "it swung: {angle}");
}

#[test]
fn bad_settings_are_errors() {
    let mut world = World::new(9.81).expect("world");
    assert!(world.step(0.0).is_err());
    assert!(world.step(f64::NAN).is_err());
    assert!(world
        .add_body(MassProperties::point(-1.0), [0.0; 3])
        .is_err());
    assert!(World::new(f64::INFINITY).is_err());
}
