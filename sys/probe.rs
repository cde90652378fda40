//! The pkg-config probe shared by the build scripts of `nlopt-sys` and
//! `ode-sys` (included with `#[path]`; unit-tested from `nlopt-sys`).
//!
//! A missing or too old library must fail the build with one line that says
//! which Debian packages to install, not a page of linker errors.

/// The one command that installs every native dependency of vbo.
pub const INSTALL_HINT: &str = "apt-get install libnlopt-dev libode-dev pkg-config";

/// The single line printed when `library` (at least `floor`) is not found.
pub fn missing_library_message(library: &str, floor: &str, cause: &str) -> String {
    let cause = cause.split_whitespace().collect::<Vec<_>>().join(" ");
    format!(
        "vbo needs {library} >= {floor} (found with pkg-config), but: {cause}; on Debian run: {INSTALL_HINT}"
    )
}

/// Probes `library` with pkg-config at version `floor` or newer, emits the
/// link flags, and returns it; on failure prints the hint and exits.
pub fn probe_or_exit(library: &str, floor: &str) -> pkg_config::Library {
    match pkg_config::Config::new()
        .atleast_version(floor)
        .probe(library)
    {
        Ok(found) => found,
        Err(err) => {
            let line = missing_library_message(library, floor, &err.to_string());
            println!("cargo:warning={line}");
            eprintln!("error: {line}");
            std::process::exit(1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_names_the_library_the_floor_and_the_debian_packages() {
        let line = missing_library_message(
            "nlopt",
            "2.7",
            "Package nlopt was not found in the pkg-config search path.\nPerhaps you should add...",
        );
        assert!(!line.contains('\n'), "one line: {line}");
        assert!(line.contains("nlopt >= 2.7"));
        assert!(line.contains("apt-get install libnlopt-dev libode-dev pkg-config"));
        assert!(line.contains("Package nlopt was not found"));
    }
}
