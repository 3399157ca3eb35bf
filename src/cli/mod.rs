//! The command line: `dem run`, `dem repl`, `dem plot`, `dem bench`.

pub mod bench;
pub mod plot;
pub mod repl;
pub mod run;
pub mod study;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "dem",
    version,
    about = "A discrete element method engine for granular matter, driven by Rhai scripts (MercuryDPM conventions)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a script: its top level sets up the scene, then the time loop runs to tmax.
    Run(run::RunArgs),
    /// Load a script's setup, then type Rhai and commands (:run, :step, :tc, :plot, :help ...).
    Repl(repl::ReplArgs),
    /// Plot columns of a .ene file to PNG or SVG (like the tutorials' gnuplot lines).
    Plot(plot::PlotArgs),
    /// Time the benchmark scenes (settle-N, tutorial 11) and report speed and memory.
    Bench(bench::BenchArgs),
    /// Speed against accuracy of every integrator on cases with closed forms, or on a scene
    /// (--scene); stability limits; writes CSV files and a chart
    Study(study::StudyArgs),
}

/// Parse `NAME=VALUE`.
pub fn parse_assignment(s: &str) -> Result<(String, String), String> {
    let (n, v) = s.split_once('=').ok_or_else(|| format!("expected NAME=VALUE, got '{s}'"))?;
    let n = n.trim();
    if n.is_empty() || !n.chars().all(|c| c.is_alphanumeric() || c == '_') {
        return Err(format!("'{n}' is not a variable name"));
    }
    Ok((n.to_string(), v.to_string()))
}

/// Options shared by commands that load a script.
#[derive(clap::Args, Debug, Clone)]
pub struct ScriptOptions {
    /// Override a top-level constant of the script (repeatable), e.g. --set rc=0.5
    #[arg(long = "set", value_name = "NAME=VALUE", value_parser = parse_assignment)]
    pub set: Vec<(String, String)>,
    /// Directory for output files (default: the current directory, like MercuryDPM)
    #[arg(long, short, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Maximum number of script operations per call (0 = unlimited)
    #[arg(long, value_name = "N", default_value_t = 500_000_000)]
    pub max_ops: u64,
}

/// Entry point of the binary; returns the process exit code.
pub fn main() -> i32 {
    let cli = Cli::parse();
    crate::script::ignore_closed_stdout();
    match cli.command {
        Command::Run(args) => run::main(args),
        Command::Repl(args) => repl::main(args),
        Command::Plot(args) => plot::main(args),
        Command::Bench(args) => bench::main(args),
        Command::Study(args) => study::main(args),
    }
}
