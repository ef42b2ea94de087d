//! The `triaid` command: run, score and compare attitude filters on simulated and recorded
//! data, and reproduce the figures of Zhu et al. (2018).
//!
//! Every command writes its files whole or not at all, and on bad input prints one line
//! naming the file, line and field, and exits with status 1.
#![forbid(unsafe_code)]

mod commands;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

/// Attitude and heading estimation with TRIAD-based angular increments (TRIAID).
///
/// Start with `triaid demo`: it simulates a RION AH100B on a two-minute flight, runs every
/// filter variant, prints their errors and cost, and writes plots.
#[derive(Debug, Parser)]
#[command(name = "triaid", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Input/output format of sample files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// Recording CSV: `t,gx,gy,gz,ax,ay,az,mx,my,mz[,qw,qx,qy,qz][,moving]` (SI units), gzip
    /// when the name ends in `.gz`.
    Csv,
    /// The AH100B's binary stream (57-byte `TM` frames).
    Ah100b,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate the AH100B on a built-in ~2 min flight (fixed seed), run every filter
    /// variant, print errors and cost per sample, and write plots.
    Demo {
        /// Folder for the plots and CSV files.
        #[arg(long, default_value = "triaid-demo")]
        out: PathBuf,
    },
    /// Simulate the AH100B on a scenario and write the samples (with truth for CSV).
    Simulate {
        /// Scenario: static, constant-rate, paper-ramp, random, flight, magnetic-disturbance.
        #[arg(long)]
        scenario: String,
        /// Duration, s (default: the scenario's own).
        #[arg(long)]
        duration: Option<f64>,
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Csv)]
        format: Format,
        /// Output file.
        #[arg(long)]
        out: PathBuf,
    },
    /// Run one filter over a file (or a serial port) and write its estimates.
    ///
    /// Writes `t,qw,qx,qy,qz` and, where the filter has them, the gyro bias
    /// (`bx,by,bz`, rad/s) and the attitude standard deviation (`sx,sy,sz`, rad, body
    /// frame); prints the samples read, fused and rejected (by reason) to stderr.
    Run {
        /// Filter name (see `triaid eval --help` for the list).
        #[arg(long)]
        filter: String,
        /// Filter configuration (TOML; keys of the filter's config, unknown keys rejected).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Input file.
        #[arg(long, required_unless_present = "serial", conflicts_with = "serial")]
        input: Option<PathBuf>,
        /// Read an AH100B from this serial port instead (needs the sensors' `serial` feature).
        #[arg(long)]
        serial: Option<String>,
        /// Input format (default: from the file name; `.ah100b`/`.bin` = AH100B, else CSV).
        #[arg(long, value_enum)]
        format: Option<Format>,
        /// Output CSV file (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Score filters on recordings with ground truth (BROAD's metric).
    ///
    /// PATH is a recording (`.csv`, `.csv.gz`) or a folder of them. Prints a markdown table
    /// (files x filters, total / heading / inclination RMSE in degrees, plus the mean row),
    /// or with `--json` exactly one JSON object: {"results":[...],"mean":[...]}.
    Eval {
        /// Comma-separated filter names (default: every variant).
        #[arg(long)]
        filters: Option<String>,
        /// Print one JSON object instead of markdown.
        #[arg(long)]
        json: bool,
        /// Recordings or folders of recordings.
        #[arg(required = true)]
        paths: Vec<PathBuf>,
    },
    /// Reproduce a figure of Zhu et al. 2018 on the AH100B model (CSV + PNG).
    Paper {
        /// Figure: 3 (increment error vs size), 4 (vs noise), 5 (TRIAID vs gyro
        /// increments), 6 (integrated gyro vs TRIAID vs truth).
        #[arg(long, value_parser = clap::value_parser!(u8).range(3..=6))]
        figure: u8,
        /// Output folder.
        #[arg(long, default_value = "triaid-paper")]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                e.exit();
            }
            // One line: clap's message without its usage block.
            let text = e.to_string();
            let message: Vec<&str> = text
                .lines()
                .take_while(|l| !l.trim().is_empty() && !l.starts_with("Usage:"))
                .map(str::trim)
                .collect();
            let message = message.join(" ");
            let message = message.strip_prefix("error: ").unwrap_or(&message);
            eprintln!("triaid: error: {message} (see `triaid --help`)");
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Demo { out } => commands::demo(&out),
        Command::Simulate {
            scenario,
            duration,
            seed,
            format,
            out,
        } => commands::simulate(&scenario, duration, seed, format, &out),
        Command::Run {
            filter,
            config,
            input,
            serial,
            format,
            out,
        } => commands::run(
            &filter,
            config.as_deref(),
            input.as_deref(),
            serial.as_deref(),
            format,
            out.as_deref(),
        ),
        Command::Eval {
            filters,
            json,
            paths,
        } => commands::eval(filters.as_deref(), json, &paths),
        Command::Paper { figure, out } => commands::paper(figure, &out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("triaid: error: {e}");
            ExitCode::FAILURE
        }
    }
}
