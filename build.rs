//! Embeds what the -sys crates found (their Cargo `links` metadata) so that
//! `vbo --version` can say which NLopt and ODE it was built against.

fn main() {
    for (key, var) in [
        ("VBO_NLOPT_BUILD_VERSION", "DEP_NLOPT_VERSION"),
        ("VBO_ODE_BUILD_VERSION", "DEP_ODE_VERSION"),
        ("VBO_ODE_PRECISION", "DEP_ODE_PRECISION"),
    ] {
        let value = std::env::var(var).unwrap_or_else(|_| "unknown".to_owned());
        println!("cargo:rustc-env={key}={value}");
        println!("cargo:rerun-if-env-changed={var}");
    }
}
