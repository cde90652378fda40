//! The `vbo` command line: parse, call the library, print.

use clap::{CommandFactory, FromArgMatches, Parser};

/// Risk-sensitive Bayesian policy search (Variational Bayesian Optimization).
#[derive(Parser, Debug)]
#[command(name = "vbo", version)]
struct Cli {}

fn main() -> anyhow::Result<()> {
    let long = vbo::build_info::long_version();
    let matches = Cli::command().long_version(long).get_matches();
    let _cli = Cli::from_arg_matches(&matches)?;
    Ok(())
}
