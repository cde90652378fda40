//! The pkg-config probe shared by the build scripts of `nlopt-sys` and
//! `ode-sys` (included with `#[path]`; unit-tested from `nlopt-sys`).
//!
//! A missing or too old library must fail the build with one line that says
//! which Debian packages to install, not a page of linker errors.

/// The one command that installs every native dependency of vbo.
pub const INSTALL_HINT: &str = "apt-get install libnlopt-dev libode-dev pkg-config";

/// The single line printed when `library` (at least `floor`) is not found;
/// `cause` is pkg-config's (long, multi-line) complaint, of which only the
/// sentence that says what is wrong is kept.
pub fn missing_library_message(library: &str, floor: &str, cause: &str) -> String {
    let flat = cause.split_whitespace().collect::<Vec<_>>().join(" ");
    let reason = ["Package ", "Requested "]
        .iter()
        .filter_map(|start| flat.find(start).map(|i| &flat[i..]))
        .next()
        .map(|rest| {
            rest.split(['.', ';'])
                .next()
                .unwrap_or(rest)
                .trim()
                .to_owned()
        })
        .unwrap_or_else(|| flat.chars().take(120).collect());
    format!(
        "vbo needs {library} >= {floor} via pkg-config ({reason}); on Debian run: {INSTALL_HINT}"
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
            eprintln!(
                "error: {}",
                missing_library_message(library, floor, &err.to_string())
            );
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
        assert!(line.contains("(Package nlopt was not found in the pkg-config search path)"));
        let old = missing_library_message(
            "ode",
            "0.16",
            "pkg-config output: Requested 'ode >= 0.16' but version of ODE is 0.13.1\nYou may...",
        );
        assert!(old.contains("(Requested 'ode >= 0"), "{old}");
        assert!(old.len() < 200, "{old}");
    }

    #[test]
    fn the_probe_finds_this_machines_nlopt_above_the_floor() {
        let found = probe_or_exit("nlopt", "2.7");
        let mut parts = found
            .version
            .split('.')
            .map(|p| p.parse::<u32>().unwrap_or(0));
        let (major, minor) = (parts.next().unwrap_or(0), parts.next().unwrap_or(0));
        assert!((major, minor) >= (2, 7), "{}", found.version);
    }
}
