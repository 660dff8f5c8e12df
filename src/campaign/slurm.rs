//! `dembreak campaign slurm FILE`: write `DIR/campaign.sbatch`, plain sbatch, for a Slurm
//! cluster. Nothing in the engine links to Slurm: the script calls `sbatch` itself.
//!
//! The script has two roles. Submitted plainly (`sbatch DIR/campaign.sbatch`) it is the
//! round's *controller*: it asks `campaign status DIR --unfinished` which members are left,
//! submits itself as an array job with one task per such member, and itself again as the
//! next round's controller, dependent on that array (`afterany`). Each array *task* runs
//! `campaign member DIR NAME --stop-after S`, which stops at the first strike boundary after S
//! seconds (a budget safely below `--time`), checkpointed. A controller that finds every
//! member done runs `dembreak analyze` on the campaign; one that finds no strike gained since
//! the last round, or the resubmissions used up, stops with a message.

use super::Manifest;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Options of `campaign slurm`.
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// `--time` of each job (Slurm's format, e.g. `02:00:00`).
    pub time: String,
    /// Wall budget of a member task (s); default: 85 % of `time` less 2 minutes.
    pub stop_after: Option<f64>,
    /// `--partition`.
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// `--mem`.
    pub mem: Option<String>,
    /// A file of site lines (module loads, environment) put before the commands.
    pub preamble: Option<PathBuf>,
    /// Resubmissions at most.
    pub max_resubmits: u32,
    /// The engine binary the jobs call (default: this executable), by absolute path.
    pub engine: Option<PathBuf>,
}

/// Seconds in a Slurm time (`MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`, `D-HH:MM:SS`).
pub fn slurm_seconds(t: &str) -> Option<f64> {
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (d.parse::<f64>().ok()?, r),
        None => (0.0, t),
    };
    let parts: Vec<f64> = rest.split(':').map(|p| p.parse::<f64>().ok()).collect::<Option<_>>()?;
    let s = match (t.contains('-'), parts.as_slice()) {
        (false, [m]) => m * 60.0,
        (false, [m, s]) => m * 60.0 + s,
        (_, [h, m, s]) => h * 3600.0 + m * 60.0 + s,
        (true, [h]) => h * 3600.0,
        (true, [h, m]) => h * 3600.0 + m * 60.0,
        _ => return None,
    };
    Some(days * 86400.0 + s)
}

fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', "'\\''"))
}

/// Write `DIR/campaign.sbatch` for the campaign file `file`; returns its path.
pub fn write_sbatch(file: &Path, opts: &SlurmOptions) -> anyhow::Result<PathBuf> {
    use crate::error::InputError;
    let (manifest, dir) = Manifest::from_file(file)?;
    manifest.write(&dir)?;
    let dir = std::fs::canonicalize(&dir)?;
    let engine = match &opts.engine {
        Some(e) => std::fs::canonicalize(e)?,
        None => std::fs::canonicalize(std::env::current_exe()?)?,
    };
    let seconds =
        slurm_seconds(&opts.time).ok_or_else(|| InputError::new("campaign slurm", "--time", "expected HH:MM:SS"))?;
    let budget = opts.stop_after.unwrap_or((0.85 * seconds - 120.0).max(30.0));
    if budget >= seconds {
        return Err(InputError::new("campaign slurm", "--stop-after", "must be below --time").into());
    }
    let preamble = match &opts.preamble {
        Some(p) => {
            std::fs::read_to_string(p).map_err(|e| InputError::new(p, "--preamble", format!("cannot read: {e}")))?
        }
        None => String::new(),
    };
    let script = dir.join("campaign.sbatch");
    let logs = dir.join("slurm");
    std::fs::create_dir_all(&logs)?;
    let mut s = String::from("#!/bin/bash\n");
    let _ = writeln!(s, "#SBATCH --job-name=dembreak-{}", manifest.name);
    let _ = writeln!(s, "#SBATCH --cpus-per-task={}", manifest.threads);
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    let _ = writeln!(s, "#SBATCH --time={}", opts.time);
    let _ = writeln!(s, "#SBATCH --output={}/%x-%A_%a.out", logs.display());
    for (flag, v) in [("partition", &opts.partition), ("account", &opts.account), ("mem", &opts.mem)] {
        if let Some(v) = v {
            let _ = writeln!(s, "#SBATCH --{flag}={v}");
        }
    }
    let _ = write!(
        s,
        "# Written by `dembreak campaign slurm {file}`. Submit with `sbatch {script}`.\n\
         # Plain submission: the round's controller; with DEMBREAK_ROLE=task: one member of an array.\n",
        file = file.display(),
        script = script.display()
    );
    if !preamble.is_empty() {
        s += "# --- site preamble ---\n";
        s += &preamble;
        if !preamble.ends_with('\n') {
            s.push('\n');
        }
        s += "# --- end of preamble ---\n";
    }
    let _ = write!(
        s,
        r#"set -u
ENGINE={engine}
DIR={dir}
SCRIPT={script}
MAX_RESUBMITS={max}
ROUND="${{DEMBREAK_ROUND:-0}}"
if [ "${{DEMBREAK_ROLE:-controller}}" = task ]; then
  name=$(sed -n "${{SLURM_ARRAY_TASK_ID}}p" "$DIR/slurm/round-$ROUND.txt")
  exec "$ENGINE" campaign member "$DIR" "$name" --stop-after {budget} --quiet
fi
todo=$("$ENGINE" campaign status "$DIR" --unfinished) || exit 1
if [ -z "$todo" ]; then
  echo "dembreak campaign: every member is done; analysing"
  exec "$ENGINE" analyze "$DIR" --out "$DIR/analysis"
fi
progress=$("$ENGINE" campaign status "$DIR" --strikes-done) || exit 1
if [ "$ROUND" -gt 0 ] && [ "$progress" = "$(cat "$DIR/slurm/progress-$((ROUND - 1)).txt" 2>/dev/null)" ]; then
  echo "dembreak campaign: round $ROUND: no member advanced since the last round ($progress strikes); stopping. See $DIR/slurm/ and each member's member.log." >&2
  exit 1
fi
if [ "$ROUND" -gt "$MAX_RESUBMITS" ]; then
  echo "dembreak campaign: $MAX_RESUBMITS resubmissions used, members still unfinished; stopping. Raise --max-resubmits or --time and submit $SCRIPT again." >&2
  exit 1
fi
echo "$progress" > "$DIR/slurm/progress-$ROUND.txt"
echo "$todo" > "$DIR/slurm/round-$ROUND.txt"
n=$(wc -l < "$DIR/slurm/round-$ROUND.txt")
array=$(sbatch --parsable --array=1-"$n" --export=ALL,DEMBREAK_ROLE=task,DEMBREAK_ROUND="$ROUND" "$SCRIPT") || exit 1
next=$(sbatch --parsable --dependency=afterany:"$array" --export=ALL,DEMBREAK_ROLE=controller,DEMBREAK_ROUND=$((ROUND + 1)) "$SCRIPT") || exit 1
echo "dembreak campaign: round $ROUND: $n member(s) in array job $array; next round: job $next"
"#,
        engine = quote(&engine),
        dir = quote(&dir),
        script = quote(&script),
        max = opts.max_resubmits,
    );
    std::fs::write(&script, s)?;
    Ok(script)
}

#[cfg(test)]
mod tests {
    use super::slurm_seconds;

    #[test]
    fn slurm_times_read_as_seconds() {
        assert_eq!(slurm_seconds("30"), Some(1800.0));
        assert_eq!(slurm_seconds("10:30"), Some(630.0));
        assert_eq!(slurm_seconds("02:00:00"), Some(7200.0));
        assert_eq!(slurm_seconds("1-12"), Some(129600.0));
        assert_eq!(slurm_seconds("1-00:00:10"), Some(86410.0));
        assert_eq!(slurm_seconds("soon"), None);
    }
}
