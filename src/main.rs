//! The `vbo` command line: parse, call the library, print (see [`cli`]).

mod cli;

use std::process::ExitCode;

/// Runs the command; on failure prints `Error: MESSAGE` and the causes the
/// message does not already contain (most library errors quote their
/// source, so the plain chain would print each cause two or three times),
/// and exits with status 1.
fn main() -> ExitCode {
    match cli::main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("{}", report(&error));
            ExitCode::FAILURE
        }
    }
}

/// `Error: TOP`, then a `Caused by:` list of the causes not already
/// quoted in the text above them.
fn report(error: &anyhow::Error) -> String {
    let mut printed = error.to_string();
    let mut text = format!("Error: {printed}");
    let mut causes = Vec::new();
    for cause in error.chain().skip(1) {
        let message = cause.to_string();
        if !printed.contains(&message) {
            printed.push_str(&message);
            causes.push(message);
        }
    }
    if !causes.is_empty() {
        text.push_str("\n\nCaused by:");
        for (i, cause) in causes.iter().enumerate() {
            text.push_str(&format!("\n    {i}: {cause}"));
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::report;

    #[test]
    fn a_cause_the_message_quotes_is_not_printed_again() {
        let error = anyhow::anyhow!("inner detail").context("outer: inner detail");
        assert_eq!(report(&error), "Error: outer: inner detail");
    }

    #[test]
    fn a_cause_the_message_leaves_out_is_listed() {
        let error = anyhow::anyhow!("inner detail").context("cannot read it");
        assert_eq!(
            report(&error),
            "Error: cannot read it\n\nCaused by:\n    0: inner detail"
        );
    }
}
