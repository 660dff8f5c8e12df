//! `dembreak`: the command line (SPEC §9). Exit status 0 done, 2 bad input, 1 other failure.

use clap::{Parser, Subcommand};
use dembreak::error::exit_status;
use dembreak::run::{run_scene, RunOptions};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "dembreak", version, about = "DEM engine that breaks particles during the simulation")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Build a scene (bed, ball) and run it.
    Run {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Number of strikes (overrides run.impacts).
        #[arg(long)]
        impacts: Option<u64>,
        /// Worker threads (default: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run { scene, out, impacts, threads, quiet } => {
            run_scene(&scene, &out, &RunOptions { impacts, threads, quiet }).map(|info| {
                if !quiet {
                    eprintln!(
                        "done: {} particles, {} steps of {:.3e} s, {:.1} s wall, {:.3e} particle-steps/s; wrote {}",
                        info.particles,
                        info.steps,
                        info.dt,
                        info.wall_time_s,
                        info.particle_steps_per_s,
                        out.display()
                    );
                }
            })
        }
    };
    if let Err(e) = result {
        // One line: the outermost context and its root cause.
        let root = e.root_cause().to_string();
        let top = e.to_string();
        if top == root {
            eprintln!("dembreak: {top}");
        } else {
            eprintln!("dembreak: {top}: {root}");
        }
        std::process::exit(exit_status(&e));
    }
}
