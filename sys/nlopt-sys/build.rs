#[path = "../probe.rs"]
mod probe;

fn main() {
    let nlopt = probe::probe_or_exit("nlopt", "2.7");
    // Read by the top-level build script as DEP_NLOPT_VERSION.
    println!("cargo:version={}", nlopt.version);
    println!("cargo:rerun-if-changed=../probe.rs");
}
