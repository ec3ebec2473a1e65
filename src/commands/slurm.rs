//! `hardsoft slurm`: the scripts that run a scene's shards as a Slurm job
//! array and merge them when every task has finished, with preemption
//! handled by checkpoint, requeue and resume.
//!
//! Layout below `OUT`:
//!
//! ```text
//! OUT/slurm/shards.sbatch   the job array: task K runs shard K/M into OUT/shards/K/
//! OUT/slurm/merge.sbatch    `hardsoft merge OUT/merged OUT/shards/1 … OUT/shards/M`
//! OUT/slurm/submit.sh       submits the array, then the merge with afterok on it
//! OUT/slurm/<scene>.toml    the resolved scene (when it came from a file)
//! OUT/slurm/logs/           the jobs' output
//! ```
//!
//! The scripts name every path absolutely and no host: they run unchanged
//! on any cluster whose nodes share the filesystem holding `OUT`, the scene
//! and the binary.

use anyhow::{bail, Context};
use hardsoft_reference::scenes;
use hardsoft_series::write_atomic;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The array script.
pub const SHARDS_SCRIPT: &str = "shards.sbatch";
/// The merge script.
pub const MERGE_SCRIPT: &str = "merge.sbatch";
/// The script that submits both.
pub const SUBMIT_SCRIPT: &str = "submit.sh";
/// Seconds before the time limit at which Slurm warns the shards.
pub const WARNING_S: u64 = 120;
/// Exit statuses of a run stopped by a signal after writing its checkpoint:
/// 128 + SIGTERM, and 128 + SIGINT (what earlier builds return for both).
pub const CHECKPOINTED_STATUSES: [i32; 2] = [143, 130];
/// The merged run's folder below `OUT`.
pub const MERGED_DIR: &str = "merged";
/// The shard folders' parent below `OUT`.
pub const SHARDS_DIR: &str = "shards";

/// What `hardsoft slurm` was asked for.
#[derive(Clone, Debug)]
pub struct SlurmOptions {
    pub shards: usize,
    pub partition: Option<String>,
    /// `[D-]HH:MM:SS`, checked by [`check_time`].
    pub time: Option<String>,
    pub cpus: usize,
    /// The hardsoft binary the scripts run (absolute).
    pub hardsoft: PathBuf,
    /// Requeues of one task after a checkpointed stop, at most.
    pub max_requeues: u32,
}

/// What the scripts run: the scene as the task's command line names it.
#[derive(Clone, Debug)]
pub struct Job {
    pub name: String,
    /// A built-in name, or the absolute path of the scene file the scripts read.
    pub scene_arg: String,
    /// `OUT`, absolute.
    pub out: PathBuf,
}

/// What [`write_scripts`] wrote.
#[derive(Clone, Debug)]
pub struct Scripts {
    pub dir: PathBuf,
    pub shards: PathBuf,
    pub merge: PathBuf,
    pub submit: PathBuf,
    pub tasks: usize,
}

/// `[D-]HH:MM:SS` (Slurm's `--time`), longer than the warning.
pub fn check_time(t: &str) -> anyhow::Result<u64> {
    let bad = || anyhow::anyhow!("--time = `{t}`: give HH:MM:SS or D-HH:MM:SS (minutes and seconds below 60)");
    let (days, hms) = match t.split_once('-') {
        Some((d, rest)) => (d.parse::<u64>().map_err(|_| bad())?, rest),
        None => (0, t),
    };
    let parts: Vec<u64> = hms.split(':').map(|p| p.parse::<u64>().map_err(|_| bad())).collect::<Result<_, _>>()?;
    let [h, m, s] = parts[..] else { return Err(bad()) };
    if m >= 60 || s >= 60 {
        return Err(bad());
    }
    let total = ((days * 24 + h) * 60 + m) * 60 + s;
    if total <= 2 * WARNING_S {
        bail!(
            "--time = {t} is {total} s: the shards are warned {WARNING_S} s before the limit to write their \
             checkpoint, so give more than {} s",
            2 * WARNING_S
        );
    }
    Ok(total)
}

/// Resolves SCENE, checks the options and writes the three scripts into
/// `out/slurm/`.
pub fn prepare(spec: &str, out: Option<&Path>, opts: &SlurmOptions) -> anyhow::Result<(Job, Scripts)> {
    let composite = super::report::ALIASES.iter().find(|(a, _)| *a == spec).map_or(spec, |(_, n)| *n);
    if let Some((name, parts)) = super::report::COMPOSITES.iter().find(|(n, _)| *n == composite) {
        // The report's underlying runs are shardable one by one; the
        // report then reuses finished runs found under its `runs/`.
        bail!(
            "`{spec}` is a report of several runs ({}); hardsoft slurm takes one scene: write the scripts of \
             each with `hardsoft slurm <scene> --shards M --out DIR/<scene>`, move each DIR/<scene>/merged to \
             reports/{name}/runs/<scene>; `hardsoft report {name}` takes a finished run of the same resolved \
             scene found there instead of running it",
            parts.join(", ")
        );
    }
    let (name, scene) = scenes::load(spec)?;
    if opts.shards == 0 {
        bail!("--shards = 0: give at least one shard");
    }
    // The split every shard will compute: refused here, before any job is
    // queued, when M exceeds the scene's tasks.
    hardsoft_runner::shard::partition(&scene, opts.shards)
        .map_err(|e| anyhow::anyhow!("--shards {}: {e}", opts.shards))?;
    let tasks = hardsoft_runner::shard::tasks(&scene).len();
    if opts.cpus == 0 {
        bail!("--cpus = 0: give at least one CPU per task");
    }
    if let Some(t) = &opts.time {
        check_time(t)?;
    }
    if let Some(p) = &opts.partition {
        if p.is_empty() || p.chars().any(|c| c.is_whitespace() || c == '\'' || c == '"') {
            bail!("--partition = `{p}`: a partition name has no spaces or quotes");
        }
    }
    let out = out.map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("runs").join(format!("{name}-slurm")));
    std::fs::create_dir_all(out.join("slurm").join("logs"))
        .with_context(|| format!("cannot create {}", out.join("slurm/logs").display()))?;
    let out = std::fs::canonicalize(&out).with_context(|| format!("cannot resolve {}", out.display()))?;
    let dir = out.join("slurm");
    let scene_arg = if Path::new(spec).is_file() {
        // The resolved scene beside the scripts: a later edit of the
        // user's file cannot change what the shards of this run compute.
        let file = dir.join(format!("{name}.toml"));
        write_atomic(&file, scene.to_toml().as_bytes())?;
        file.display().to_string()
    } else {
        name.clone()
    };
    let job = Job { name, scene_arg, out };
    let scripts = write_scripts(&job, opts, tasks)?;
    Ok((job, scripts))
}

/// Writes the scripts of `job` (see the module notes).
pub fn write_scripts(job: &Job, opts: &SlurmOptions, tasks: usize) -> anyhow::Result<Scripts> {
    let dir = job.out.join("slurm");
    let s = Scripts {
        shards: dir.join(SHARDS_SCRIPT),
        merge: dir.join(MERGE_SCRIPT),
        submit: dir.join(SUBMIT_SCRIPT),
        dir,
        tasks,
    };
    for (path, text) in [
        (&s.shards, shards_script(job, opts)),
        (&s.merge, merge_script(job, opts)),
        (&s.submit, submit_script(job, opts, &s)),
    ] {
        write_atomic(path, text.as_bytes())?;
        make_executable(path)?;
    }
    Ok(s)
}

fn make_executable(p: &Path) -> anyhow::Result<()> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o755))
        .with_context(|| format!("cannot make {} executable", p.display()))
}

/// A word for `sh`, single-quoted unless plain.
fn q(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:+,@%".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

fn written_by() -> String {
    let args: Vec<String> = std::env::args().skip(1).map(|a| q(&a)).collect();
    format!(
        "Written by hardsoft {} (commit {}): hardsoft {}",
        env!("CARGO_PKG_VERSION"),
        hardsoft_series::provenance::GIT_COMMIT,
        args.join(" ")
    )
}

/// The `#SBATCH` lines both jobs share.
fn common_directives(s: &mut String, opts: &SlurmOptions) {
    if let Some(p) = &opts.partition {
        let _ = writeln!(s, "#SBATCH --partition={p}");
    }
    if let Some(t) = &opts.time {
        let _ = writeln!(s, "#SBATCH --time={t}");
    }
}

fn shards_script(job: &Job, opts: &SlurmOptions) -> String {
    let m = opts.shards;
    let out = job.out.display().to_string();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "#!/bin/bash\n\
         # The run `{name}` as {m} shards in a Slurm job array: task K runs\n\
         #   hardsoft run {scene} --shard K/{m} --out {out}/{SHARDS_DIR}/K\n\
         # and {MERGE_SCRIPT} puts the shards together once every task has succeeded\n\
         # ({SUBMIT_SCRIPT} submits both; `hardsoft merge` checks scene, build and initial states).\n\
         # {by}\n\
         #\n\
         # Shared filesystem: {out}, the scene and the hardsoft binary must be\n\
         # at these absolute paths on every compute node (a cluster's home or project\n\
         # filesystem). Nothing here names a host: the tasks run wherever Slurm puts them.\n\
         #\n\
         # Time limits and preemption: Slurm sends SIGTERM to the task's step {WARNING_S} s\n\
         # before the time limit (--signal); hardsoft then writes its checkpoint into the\n\
         # shard folder and exits with status 143 (130 from earlier builds), and this script\n\
         # requeues its own task (scontrol requeue), at most HARDSOFT_MAX_REQUEUES times\n\
         # (default {max}). A task preempted or requeued by the scheduler gets the same\n\
         # SIGTERM. On every start the script looks at the shard folder: finished ({SHARD_MARK})\n\
         # -> nothing to do; a checkpoint -> `hardsoft run --resume`; else a fresh start.\n\
         # The merge waits with afterok on the whole array, so it runs once every task has\n\
         # ended successfully, requeues included; a task that fails otherwise (any other\n\
         # exit status) keeps it from running, and the job's log says why.",
        name = job.name,
        scene = q(&job.scene_arg),
        by = written_by(),
        max = opts.max_requeues,
    );
    let _ = writeln!(s, "#SBATCH --job-name=hardsoft-{}", job.name);
    let _ = writeln!(s, "#SBATCH --array=1-{m}");
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    let _ = writeln!(s, "#SBATCH --cpus-per-task={}", opts.cpus);
    common_directives(&mut s, opts);
    let _ = writeln!(s, "#SBATCH --signal=TERM@{WARNING_S}");
    let _ = writeln!(s, "#SBATCH --requeue");
    let _ = writeln!(s, "#SBATCH --open-mode=append");
    let _ = writeln!(s, "#SBATCH --output={out}/slurm/logs/shard-%a.out");
    let _ = writeln!(
        s,
        r#"
set -u
# The binary that wrote these scripts; HARDSOFT=/path/to/hardsoft overrides it.
HARDSOFT="${{HARDSOFT:-{bin}}}"
SCENE={scene}
OUT={qout}
M={m}
K="${{SLURM_ARRAY_TASK_ID:?submit this script with sbatch: it is a job array}}"
SHARD="$OUT/{SHARDS_DIR}/$K"
MAX_REQUEUES="${{HARDSOFT_MAX_REQUEUES:-{max}}}"
# The engines' threads: the CPUs Slurm gave the task.
export RAYON_NUM_THREADS="${{SLURM_CPUS_PER_TASK:-{cpus}}}"
mkdir -p "$OUT/{SHARDS_DIR}"

echo "hardsoft shard $K/$M of job ${{SLURM_ARRAY_JOB_ID:-?}} on $(hostname), start $((${{SLURM_RESTART_COUNT:-0}} + 1)), $(date -u +%FT%TZ)"
if [ -f "$SHARD/{SHARD_MARK}" ]; then
  echo "shard $K/$M is finished in $SHARD: nothing to do"
  exit 0
elif [ -d "$SHARD/{CHECKPOINT_DIR}" ]; then
  echo "resuming shard $K/$M from its checkpoint in $SHARD"
  srun --ntasks=1 "$HARDSOFT" run --resume "$SHARD" --quiet
else
  srun --ntasks=1 "$HARDSOFT" run "$SCENE" --shard "$K/$M" --out "$SHARD" --quiet
fi
status=$?
case $status in
  0)
    exit 0
    ;;
  {stopped})
    # Stopped by a signal after writing the checkpoint.
    if [ "${{SLURM_RESTART_COUNT:-0}}" -ge "$MAX_REQUEUES" ]; then
      echo "shard $K/$M stopped with its checkpoint after $MAX_REQUEUES requeues: not requeued again;" \
        "continue it with: hardsoft run --resume $SHARD" >&2
      exit "$status"
    fi
    echo "shard $K/$M stopped with its checkpoint (status $status): requeueing it"
    scontrol requeue "${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}"
    exit 0
    ;;
  *)
    echo "shard $K/$M failed with status $status (see above); the merge will not run" >&2
    exit "$status"
    ;;
esac"#,
        bin = q(&opts.hardsoft.display().to_string()),
        scene = q(&job.scene_arg),
        qout = q(&out),
        max = opts.max_requeues,
        cpus = opts.cpus,
        stopped = CHECKPOINTED_STATUSES.map(|c| c.to_string()).join("|"),
    );
    s
}

/// The file a finished shard folder holds.
const SHARD_MARK: &str = hardsoft_series::shard::SHARD_FILE;
/// The folder of an interrupted run's checkpoint.
const CHECKPOINT_DIR: &str = hardsoft_runner::checkpoint::DIR;

fn merge_script(job: &Job, opts: &SlurmOptions) -> String {
    let out = job.out.display().to_string();
    let m = opts.shards;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "#!/bin/bash\n\
         # Puts the {m} shards of the run `{name}` together into {out}/{MERGED_DIR}: the\n\
         # folder a single `hardsoft run` writes (data files byte-identical). Submitted by\n\
         # {SUBMIT_SCRIPT} to start once every task of the array has succeeded (afterok).\n\
         # `hardsoft merge` refuses missing, duplicated or mismatched shards and then\n\
         # writes nothing; it also refuses a {MERGED_DIR} folder that is not empty.\n\
         # {by}\n\
         # Shared filesystem: as for {SHARDS_SCRIPT}.",
        name = job.name,
        by = written_by(),
    );
    let _ = writeln!(s, "#SBATCH --job-name=hardsoft-{}-merge", job.name);
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    let _ = writeln!(s, "#SBATCH --cpus-per-task=1");
    common_directives(&mut s, opts);
    let _ = writeln!(s, "#SBATCH --output={out}/slurm/logs/merge.out");
    let _ = writeln!(
        s,
        r#"
set -eu
HARDSOFT="${{HARDSOFT:-{bin}}}"
OUT={qout}
M={m}
shards=()
for k in $(seq 1 "$M"); do
  shards+=("$OUT/{SHARDS_DIR}/$k")
done
echo "hardsoft merge of $M shards on $(hostname), $(date -u +%FT%TZ)"
srun --ntasks=1 "$HARDSOFT" merge "$OUT/{MERGED_DIR}" "${{shards[@]}}""#,
        bin = q(&opts.hardsoft.display().to_string()),
        qout = q(&out),
    );
    s
}

fn submit_script(job: &Job, opts: &SlurmOptions, scripts: &Scripts) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"#!/bin/bash
# Submits the {m} shards of the run `{name}` as a job array, then the merge,
# which starts once every task of the array has succeeded (afterok on the
# array's job id). Prints both job ids. SBATCH=... picks another sbatch.
# {by}
set -eu
SBATCH="${{SBATCH:-sbatch}}"
mkdir -p {logs}
# --parsable prints "jobid" or "jobid;cluster".
array=$("$SBATCH" --parsable {shards})
array="${{array%%;*}}"
merge=$("$SBATCH" --parsable --dependency=afterok:"$array" {merge})
merge="${{merge%%;*}}"
echo "shards: job array $array (tasks 1-{m})"
echo "merge: job $merge (after every task of $array succeeds), into {merged}""#,
        m = opts.shards,
        name = job.name,
        by = written_by(),
        logs = q(&scripts.dir.join("logs").display().to_string()),
        shards = q(&scripts.shards.display().to_string()),
        merge = q(&scripts.merge.display().to_string()),
        merged = job.out.join(MERGED_DIR).display(),
    );
    s
}

/// Runs `submit.sh` and returns the array's and the merge's job ids.
pub fn submit(scripts: &Scripts) -> anyhow::Result<(String, String, String)> {
    let o = std::process::Command::new("bash")
        .arg(&scripts.submit)
        .output()
        .with_context(|| format!("cannot run {}", scripts.submit.display()))?;
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    if !o.status.success() {
        bail!("{} failed ({}): {}{}", scripts.submit.display(), o.status, text, String::from_utf8_lossy(&o.stderr));
    }
    let id = |prefix: &str| -> anyhow::Result<String> {
        text.lines()
            .find_map(|l| l.strip_prefix(prefix))
            .and_then(|r| r.split_whitespace().next())
            .map(str::to_string)
            .with_context(|| format!("{} printed no `{prefix}` line: {text}", scripts.submit.display()))
    };
    Ok((id("shards: job array ")?, id("merge: job ")?, text))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_limits_are_checked() {
        assert_eq!(check_time("01:00:00").unwrap(), 3600);
        assert_eq!(check_time("2-00:10:00").unwrap(), 2 * 86400 + 600);
        for bad in ["1:00", "01:60:00", "x-01:00:00", "", "01:00:00:00"] {
            assert!(check_time(bad).unwrap_err().to_string().contains("HH:MM:SS"), "{bad}");
        }
        let e = check_time("00:03:00").unwrap_err().to_string();
        assert!(e.contains("more than 240 s"), "{e}");
    }

    #[test]
    fn words_are_quoted_for_the_shell() {
        assert_eq!(q("/a/b-c.toml"), "/a/b-c.toml");
        assert_eq!(q("/a b/it's"), "'/a b/it'\\''s'");
    }
}
