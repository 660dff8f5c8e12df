//! `dembreak`: the command line (README, "Commands"). Exit status 0 done, 2 bad input, 1 other failure,
//! 130 interrupted (after writing a checkpoint).
#![warn(clippy::too_many_lines)]

use clap::{Parser, Subcommand};
use dembreak::error::exit_status;
use dembreak::run::{extend, request_stop, run_scene, RunInfo, RunOptions};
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
        /// Run even when more than 1e10 steps are expected.
        #[arg(long)]
        allow_long: bool,
    },
    /// Restart from a checkpoint and run N more strikes (finishing an interrupted one first).
    Extend {
        /// Checkpoint (HDF5) written by run or extend.
        checkpoint: PathBuf,
        /// Strikes to add.
        #[arg(long)]
        impacts: u64,
        /// Output folder (CSV rows are appended there).
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
        /// Run even when more than 1e10 steps are expected.
        #[arg(long)]
        allow_long: bool,
    },
    /// Print what a checkpoint holds, in words.
    Inspect {
        /// Checkpoint (HDF5).
        file: PathBuf,
    },
    /// Write a start state shared with LAMMPS for timing (scripts/compare-lammps.sh): DIR/case.toml
    /// (a dembreak scene) and DIR/case.data (a LAMMPS data file).
    PeerCase {
        /// `polydisperse` (a settled bed of the feed and four fragment classes, one ball) or
        /// `tiles` (10 x 10 tiles of the study's settled bed, a ball per tile; --tiles K for K x K).
        kind: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Time step (s).
        #[arg(long, default_value_t = 2e-5)]
        dt: f64,
        /// Simulated time of the timed run (s).
        #[arg(long, default_value_t = 0.1)]
        time: f64,
        /// Tiles along x and y for `tiles` (K x K tiles, 51 K² spheres).
        #[arg(long, default_value_t = dembreak::peer::TILES)]
        tiles: usize,
    },
    /// Ensembles of runs (scenes × seeds × strikes) that resume after any stop.
    Campaign {
        #[command(subcommand)]
        action: CampaignCommand,
    },
    /// Fits, tables and PNG plots from one or more run folders (seeds of a scene form an ensemble).
    Analyze {
        /// Run folders written by run or extend.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder for the tables and plots.
        #[arg(long, default_value = "analysis")]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum CampaignCommand {
    /// Run every unfinished member, N at a time; each resumes from its newest good snapshot.
    Run {
        /// Campaign file (TOML).
        file: PathBuf,
        /// Members at once (default: cores / threads per member).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Resume members that another engine version ran.
        #[arg(long)]
        allow_engine_change: bool,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
    /// One line per member: strikes done of asked, wall time, state.
    Status {
        /// Campaign folder.
        dir: PathBuf,
        /// Print only the names of unfinished members, one per line (for scripts).
        #[arg(long)]
        unfinished: bool,
        /// Print only the strikes done over all members (for scripts).
        #[arg(long)]
        strikes_done: bool,
    },
    /// Run or continue one member.
    Member {
        /// Campaign folder.
        dir: PathBuf,
        /// Member name.
        name: String,
        /// Stop at the first strike boundary after S seconds, checkpointed (exit 0).
        #[arg(long)]
        stop_after: Option<f64>,
        /// Resume a member that another engine version ran.
        #[arg(long)]
        allow_engine_change: bool,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
    /// Write DIR/campaign.sbatch: a self-resubmitting Slurm array job, one task per member.
    Slurm {
        /// Campaign file (TOML).
        file: PathBuf,
        /// Time limit of each job (Slurm format).
        #[arg(long, default_value = "02:00:00")]
        time: String,
        /// Wall budget of a member task in seconds (default: 85 % of --time less 2 minutes).
        #[arg(long)]
        stop_after: Option<f64>,
        /// Slurm partition.
        #[arg(long)]
        partition: Option<String>,
        /// Slurm account.
        #[arg(long)]
        account: Option<String>,
        /// Memory per job (Slurm format).
        #[arg(long)]
        mem: Option<String>,
        /// File of site lines (module loads) put before the commands.
        #[arg(long)]
        preamble: Option<PathBuf>,
        /// Resubmissions at most.
        #[arg(long, default_value_t = 20)]
        max_resubmits: u32,
        /// Submit it with sbatch and print the job id.
        #[arg(long)]
        submit: bool,
    },
}

fn campaign(action: CampaignCommand) -> anyhow::Result<()> {
    use dembreak::campaign::*;
    match action {
        CampaignCommand::Run { file, jobs, allow_engine_change, quiet } => {
            let opts = CampaignRunOptions { jobs, allow_engine_change, quiet, engine: None };
            let dir = run_campaign(&file, &opts, &dembreak::run::stop_requested)?;
            if !quiet {
                eprint!("{}", status_table(&status(&dir)?));
            }
            Ok(())
        }
        CampaignCommand::Status { dir, unfinished, strikes_done } => {
            let lines = status(&dir)?;
            if unfinished {
                for l in lines.iter().filter(|l| l.state != "done") {
                    println!("{}", l.name);
                }
            } else if strikes_done {
                println!("{}", lines.iter().map(|l| l.done.min(l.asked)).sum::<u64>());
            } else {
                print!("{}", status_table(&lines));
            }
            Ok(())
        }
        CampaignCommand::Member { dir, name, stop_after, allow_engine_change, quiet } => {
            let outcome = run_member(&dir, &name, &MemberOptions { stop_after, allow_engine_change, quiet })?;
            if let MemberOutcome::Busy(holder) = &outcome {
                // Always said, also with --quiet: a second runner must learn why it did nothing.
                eprintln!("dembreak: member {name}: skipped: already being run by {holder}");
                return Ok(());
            }
            if !quiet {
                eprintln!("member {name}: {outcome:?}");
            }
            Ok(())
        }
        CampaignCommand::Slurm { file, time, stop_after, partition, account, mem, preamble, max_resubmits, submit } => {
            let opts =
                SlurmOptions { time, stop_after, partition, account, mem, preamble, max_resubmits, engine: None };
            let script = write_sbatch(&file, &opts)?;
            println!("wrote {}", script.display());
            if submit {
                let o = std::process::Command::new("sbatch").arg("--parsable").arg(&script).output()?;
                if !o.status.success() {
                    anyhow::bail!("sbatch failed: {}", String::from_utf8_lossy(&o.stderr).trim());
                }
                println!("submitted job {}", String::from_utf8_lossy(&o.stdout).trim());
            }
            Ok(())
        }
    }
}

fn report(info: &RunInfo, out: &std::path::Path, quiet: bool) {
    if !quiet {
        eprintln!(
            "done: {} strikes, {} particles, {} steps (dt now {:.3e} s), {:.1} s wall, {:.3e} particle-steps/s; wrote {}",
            info.impacts,
            info.particles,
            info.steps,
            info.dt,
            info.wall_time_s,
            info.particle_steps_per_s,
            out.display()
        );
    }
}

fn peer_case(kind: &str, out: &std::path::Path, dt: f64, time: f64, tiles: usize) -> anyhow::Result<()> {
    use dembreak::peer::{write_case, PeerCase};
    let case = match kind {
        "polydisperse" => PeerCase::Polydisperse,
        "tiles" if (1..=200).contains(&tiles) => PeerCase::Tiles(tiles),
        "tiles" => {
            return Err(dembreak::error::InputError::new("peer-case", "--tiles", "must be 1 to 200").into());
        }
        _ => return Err(dembreak::error::InputError::new("peer-case", "kind", "expected polydisperse or tiles").into()),
    };
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let n = write_case(case, out, dt, time, 0, root)?;
    println!("peer-case: {kind}: {n} spheres; wrote {0}/case.toml and {0}/case.data", out.display());
    Ok(())
}

fn main() {
    // A parent that opened HDF5 files without close-on-exec (HDF5's own opens) may have passed
    // their locked descriptors on: drop them, so this process never holds another's lock.
    dembreak::h5::close_inherited();
    let cli = Cli::parse();
    let stoppable = matches!(
        cli.command,
        Command::Run { .. }
            | Command::Extend { .. }
            | Command::Campaign { action: CampaignCommand::Run { .. } | CampaignCommand::Member { .. } }
    );
    if stoppable {
        // Ctrl-C and SIGTERM: finish the step, write a checkpoint, exit 130.
        if let Err(e) = ctrlc::set_handler(request_stop) {
            eprintln!("dembreak: warning: cannot install the interrupt handler: {e}");
        }
    }
    let result = match cli.command {
        Command::Run { scene, out, impacts, threads, quiet, allow_long } => {
            run_scene(&scene, &out, &RunOptions { impacts, threads, quiet, allow_long })
                .map(|i| report(&i, &out, quiet))
        }
        Command::Extend { checkpoint, impacts, out, threads, quiet, allow_long } => {
            extend(&checkpoint, &out, &RunOptions { impacts: Some(impacts), threads, quiet, allow_long })
                .map(|i| report(&i, &out, quiet))
        }
        Command::Inspect { file } => dembreak::io::inspect::describe(&file).map(|s| print!("{s}")).map_err(Into::into),
        Command::PeerCase { kind, out, dt, time, tiles } => peer_case(&kind, &out, dt, time, tiles),
        Command::Campaign { action } => campaign(action),
        Command::Analyze { dirs, out } => dembreak::analysis::analyze(&dirs, &out).map(|r| {
            for w in &r.warnings {
                eprintln!("{w}");
            }
            println!("analyze: {} runs; wrote {} files into {}", r.runs, r.files.len(), out.display());
        }),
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
