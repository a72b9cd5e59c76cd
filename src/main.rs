//! The `pulso` binary: thin subcommands over the library.

use std::fs::File;
use std::io::{self, BufReader, BufWriter};
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use pulso::api::Limits;
use pulso::cli::run_batch;

#[derive(Parser)]
#[command(
    name = "pulso",
    version,
    about = "Analysis of sampled-data control systems"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// NDJSON requests in (stdin or --input), NDJSON results out (stdout or --output), offline.
    Batch {
        /// Input file (default: standard input).
        #[arg(long)]
        input: Option<PathBuf>,
        /// Output file (default: standard output).
        #[arg(long)]
        output: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Batch { input, output }) => batch(input, output),
        None => {
            eprintln!("pulso: give a subcommand (batch); see --help");
            ExitCode::from(2)
        }
    }
}

fn batch(input: Option<PathBuf>, output: Option<PathBuf>) -> ExitCode {
    let limits = Limits::default();
    let reader: Box<dyn io::BufRead> = match input {
        Some(p) => match File::open(&p) {
            Ok(f) => Box::new(BufReader::new(f)),
            Err(e) => {
                eprintln!("pulso batch: cannot open {}: {e}", p.display());
                return ExitCode::from(1);
            }
        },
        None => Box::new(BufReader::new(io::stdin().lock())),
    };
    let writer: Box<dyn io::Write> = match output {
        Some(p) => match File::create(&p) {
            Ok(f) => Box::new(BufWriter::new(f)),
            Err(e) => {
                eprintln!("pulso batch: cannot create {}: {e}", p.display());
                return ExitCode::from(1);
            }
        },
        None => Box::new(BufWriter::new(io::stdout().lock())),
    };
    match run_batch(reader, writer, &limits) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pulso batch: {e}");
            ExitCode::from(1)
        }
    }
}
