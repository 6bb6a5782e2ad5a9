//! `glider sweep slurm`: the plan as a Slurm job array. `DIR/sweep.sbatch`
//! runs cell `$SLURM_ARRAY_TASK_ID` with `glider sweep cell` (requeue-safe:
//! a cell resumes from its checkpoint, a finished cell is a no-op);
//! `DIR/fallback.sbatch` then runs the fallbacks of the cells outside the
//! tolerance (`glider sweep run`, one task: a fallback may start from
//! another cell's result; submitted with `--dependency=afterany:ARRAY_JOB_ID`);
//! `DIR/collect.sbatch` runs `glider sweep collect` once that has succeeded
//! (`--dependency=afterok:FALLBACK_JOB_ID`). Logs go
//! to `DIR/logs/` as `%A_%a` (array job, task). `DIR/oc.sbatch` solves the
//! optimal-control problems (`glider sweep oc --index slurm`, one array
//! task per problem, after the training array; a glider built with
//! `--features oc`), and collect runs again after it.
use super::plan::Plan;
use super::SweepError;
use crate::fsio::write_atomic;
use std::path::{Path, PathBuf};

/// Options of the job scripts.
#[derive(Clone, Debug)]
pub struct SlurmOptions {
    /// `--partition`, if any.
    pub partition: Option<String>,
    /// `--time` of each array task, `HH:MM:SS` (or `D-HH:MM:SS`).
    pub time: String,
    /// `--cpus-per-task` (the threads of each cell).
    pub cpus_per_task: usize,
    /// At most this many tasks at once (`%K`).
    pub max_parallel: usize,
    /// `--time` of the fallback job (all the fallbacks, one after another).
    pub fallback_time: String,
}

/// Checks a Slurm time limit `[D-]HH:MM:SS`.
pub fn valid_time(t: &str) -> bool {
    let hms = match t.split_once('-') {
        Some((d, rest)) => {
            if d.is_empty() || !d.chars().all(|c| c.is_ascii_digit()) {
                return false;
            }
            rest
        }
        None => t,
    };
    let parts: Vec<&str> = hms.split(':').collect();
    parts.len() == 3
        && parts
            .iter()
            .all(|p| !p.is_empty() && p.len() <= 3 && p.chars().all(|c| c.is_ascii_digit()))
        && parts[1].parse::<u32>().is_ok_and(|m| m < 60)
        && parts[2].parse::<u32>().is_ok_and(|s| s < 60)
}

/// Quotes `s` for a POSIX shell.
fn sh(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// The two scripts' paths and the commands that submit them.
#[derive(Clone, Debug)]
pub struct Scripts {
    /// `DIR/sweep.sbatch`.
    pub sweep: PathBuf,
    /// `DIR/collect.sbatch`.
    pub collect: PathBuf,
    /// `DIR/fallback.sbatch`.
    pub fallback: PathBuf,
    /// `DIR/oc.sbatch`.
    pub oc: PathBuf,
    /// The shell commands that submit the array and then collect.
    pub commands: Vec<String>,
    /// The shell commands that then submit the optimal-control array and
    /// collect once more after it.
    pub oc_commands: Vec<String>,
}

/// Writes `sweep.sbatch`, `fallback.sbatch`, `collect.sbatch` and
/// `oc.sbatch` into `dir` (absolute paths:
/// the cluster's nodes must see `dir` and `exe` at the same paths) and
/// creates `dir/logs/`.
///
/// # Errors
/// Bad options, I/O.
pub fn write_scripts(
    dir: &Path,
    plan: &Plan,
    exe: &Path,
    o: &SlurmOptions,
) -> Result<Scripts, SweepError> {
    let bad = |m: String| Err(SweepError::Invalid(m));
    if !valid_time(&o.time) {
        return bad(format!("--time {:?} is not [D-]HH:MM:SS", o.time));
    }
    if !valid_time(&o.fallback_time) {
        return bad(format!(
            "--fallback-time {:?} is not [D-]HH:MM:SS",
            o.fallback_time
        ));
    }
    if o.cpus_per_task == 0 {
        return bad("--cpus-per-task must be at least 1".into());
    }
    if o.max_parallel == 0 {
        return bad("--max-parallel must be at least 1".into());
    }
    if let Some(p) = &o.partition {
        if p.is_empty()
            || !p
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.,".contains(c))
        {
            return bad(format!("--partition {p:?} is not a partition name"));
        }
    }
    let dir = std::fs::canonicalize(dir).map_err(|e| SweepError::io(dir, e))?;
    let exe = std::fs::canonicalize(exe).map_err(|e| SweepError::io(exe, e))?;
    let d = dir.display().to_string();
    let g = exe.display().to_string();
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| SweepError::io(&logs, e))?;
    let n = plan.cells.len();
    let part = o
        .partition
        .as_ref()
        .map(|p| format!("#SBATCH --partition={p}\n"))
        .unwrap_or_default();
    let sweep = format!(
        "#!/bin/bash\n\
         # glider sweep: one array task per cell of {d}/plan.toml ({n} cells).\n\
         # A task resumes its cell from the checkpoint (requeue-safe); a finished cell is a no-op.\n\
         #SBATCH --job-name=glider-sweep\n\
         #SBATCH --array=0-{last}%{k}\n\
         #SBATCH --cpus-per-task={c}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --time={t}\n\
         {part}\
         #SBATCH --requeue\n\
         #SBATCH --open-mode=append\n\
         #SBATCH --output={d}/logs/sweep_%A_%a.out\n\
         #SBATCH --error={d}/logs/sweep_%A_%a.out\n\
         set -euo pipefail\n\
         GLIDER=${{GLIDER:-{gq}}}\n\
         exec \"$GLIDER\" sweep cell --dir {dq} --threads \"${{SLURM_CPUS_PER_TASK:-{c}}}\"\n",
        last = n - 1,
        k = o.max_parallel,
        c = o.cpus_per_task,
        t = o.time,
        gq = sh(&g),
        dq = sh(&d),
    );
    let collect = format!(
        "#!/bin/bash\n\
         # glider sweep: collect the cells of {d}/plan.toml once the array has succeeded.\n\
         # Submit with: sbatch --dependency=afterok:ARRAY_JOB_ID {d}/collect.sbatch\n\
         #SBATCH --job-name=glider-collect\n\
         #SBATCH --cpus-per-task={c}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --time=01:00:00\n\
         {part}\
         #SBATCH --output={d}/logs/collect_%j.out\n\
         #SBATCH --error={d}/logs/collect_%j.out\n\
         set -euo pipefail\n\
         GLIDER=${{GLIDER:-{gq}}}\n\
         exec \"$GLIDER\" sweep collect --dir {dq}\n",
        c = o.cpus_per_task,
        gq = sh(&g),
        dq = sh(&d),
    );
    let fallback = format!(
        "#!/bin/bash\n\
         # glider sweep: after the array, the fallbacks of the cells of {d}/plan.toml outside the\n\
         # tolerance (other objective's policy, continuation, another seed), one training at a time;\n\
         # it also trains any cell the array left unfinished. Resumable.\n\
         # Submit with: sbatch --dependency=afterany:ARRAY_JOB_ID {d}/fallback.sbatch\n\
         #SBATCH --job-name=glider-fallback\n\
         #SBATCH --cpus-per-task={c}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --time={t}\n\
         {part}\
         #SBATCH --requeue\n\
         #SBATCH --open-mode=append\n\
         #SBATCH --output={d}/logs/fallback_%j.out\n\
         #SBATCH --error={d}/logs/fallback_%j.out\n\
         set -euo pipefail\n\
         GLIDER=${{GLIDER:-{gq}}}\n\
         exec \"$GLIDER\" sweep run --dir {dq} --jobs 1 --cores \"${{SLURM_CPUS_PER_TASK:-{c}}}\"\n",
        c = o.cpus_per_task,
        t = o.fallback_time,
        gq = sh(&g),
        dq = sh(&d),
    );
    let problems = super::oc::problems(&dir, plan).len();
    let oc = format!(
        "#!/bin/bash\n\
         # glider sweep oc: one array task per optimal-control problem of {d}/plan.toml ({problems}).\n\
         # Needs a glider built with --features oc (IPOPT). A solved problem is a no-op; a failed\n\
         # solve is recorded in oc/NAME.failed.json and its task fails.\n\
         #SBATCH --job-name=glider-oc\n\
         #SBATCH --array=0-{last}%{k}\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --time={t}\n\
         {part}\
         #SBATCH --requeue\n\
         #SBATCH --open-mode=append\n\
         #SBATCH --output={d}/logs/oc_%A_%a.out\n\
         #SBATCH --error={d}/logs/oc_%A_%a.out\n\
         set -euo pipefail\n\
         GLIDER=${{GLIDER:-{gq}}}\n\
         exec \"$GLIDER\" sweep oc --dir {dq} --index slurm\n",
        last = problems.saturating_sub(1),
        k = o.max_parallel,
        t = o.time,
        gq = sh(&g),
        dq = sh(&d),
    );
    let sweep_path = dir.join("sweep.sbatch");
    let collect_path = dir.join("collect.sbatch");
    let oc_path = dir.join("oc.sbatch");
    let fallback_path = dir.join("fallback.sbatch");
    for (p, text) in [
        (&sweep_path, &sweep),
        (&collect_path, &collect),
        (&fallback_path, &fallback),
        (&oc_path, &oc),
    ] {
        write_atomic(p, text.as_bytes()).map_err(|e| SweepError::io(p, e))?;
    }
    let commands = vec![
        format!(
            "jid=$(sbatch --parsable {})",
            sh(&sweep_path.display().to_string())
        ),
        format!(
            "fjid=$(sbatch --parsable --dependency=afterany:${{jid%%;*}} {})",
            sh(&fallback_path.display().to_string())
        ),
        format!(
            "sbatch --dependency=afterok:${{fjid%%;*}} {}",
            sh(&collect_path.display().to_string())
        ),
    ];
    let oc_commands = vec![
        format!(
            "ojid=$(sbatch --parsable --dependency=afterok:${{fjid%%;*}} {})",
            sh(&oc_path.display().to_string())
        ),
        format!(
            "sbatch --dependency=afterany:${{ojid%%;*}} {}",
            sh(&collect_path.display().to_string())
        ),
    ];
    Ok(Scripts {
        sweep: sweep_path,
        collect: collect_path,
        fallback: fallback_path,
        oc: oc_path,
        commands,
        oc_commands,
    })
}
