#[path = "../probe.rs"]
mod probe;

fn main() {
    let ode = probe::probe_or_exit("ode", "0.16");
    // Debian's ode.pc declares the floating-point type ODE was built with;
    // every declaration in this crate uses f64 for dReal.
    let precision = pkg_config::get_variable("ode", "precision").unwrap_or_default();
    if precision != "dDOUBLE" {
        let line = probe::missing_library_message(
            "ode",
            "0.16",
            &format!(
                "ode.pc declares precision={precision:?}, vbo needs dDOUBLE (Debian's libode-dev)"
            ),
        );
        eprintln!("error: {line}");
        std::process::exit(1);
    }
    // Read by the top-level build script as DEP_ODE_VERSION / DEP_ODE_PRECISION.
    println!("cargo:version={}", ode.version);
    println!("cargo:precision={precision}");
    println!("cargo:rerun-if-changed=../probe.rs");
}
