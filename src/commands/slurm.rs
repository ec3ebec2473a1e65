//! `hardsoft slurm`: the scripts that run a scene's shards as a Slurm job
//! array and merge them when every task has finished, with preemption
//! handled by checkpoint, requeue and resume.
//!
//! Layout below `OUT` for one scene (`hardsoft slurm SCENE`):
//!
//! ```text
//! OUT/slurm/shards.sbatch   the job array: task K runs shard K/M into OUT/shards/K/
//! OUT/slurm/merge.sbatch    `hardsoft merge OUT/merged OUT/shards/1 … OUT/shards/M`
//! OUT/slurm/submit.sh       submits the array, then the merge with afterok on it
//! OUT/slurm/<scene>.toml    the resolved scene (when it came from a file or --set)
//! OUT/slurm/logs/           the jobs' output
//! ```
//!
//! For a report made of several runs (`hardsoft slurm fig1|fig2|fig4`, or
//! `--report SCENE`) or a calibration (`--calibrate SCENE`), `OUT` is the
//! command's own output folder: array task K runs `hardsoft report|calibrate
//! … --shard K/M --out OUT` (the same command on a restart: it resumes a
//! checkpointed shard and skips the finished parts), which writes into
//! `OUT/shards/K/<the run's folder under OUT>`; the merge job runs `hardsoft
//! merge` of each run into its folder under `OUT` (a run merged already is
//! left alone), then the command without `--shard`, which only renders or
//! fits. The folders come from the same plan as `--shard`'s
//! ([`crate::commands::shards::SharePlan`]), so the merge script names
//! exactly the folders the shards fill. `--quick` and `--set` are passed on
//! to every command line.
//!
//! The scripts name every path absolutely and no host: they run unchanged
//! on any cluster whose nodes share the filesystem holding `OUT`, the scene
//! and the binary.

use crate::commands::shards::{quote, Merge, SharePlan};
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
    /// `--set KEY=VALUE` overrides of the scene's keys.
    pub sets: Vec<String>,
    /// `--quick` (of a report).
    pub quick: bool,
}

/// What the array runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// One scene's run (`hardsoft run SCENE --shard K/M`).
    Run,
    /// `hardsoft report SCENE|COMPOSITE --shard K/M`.
    Report,
    /// `hardsoft calibrate SCENE --shard K/M`.
    Calibrate,
}

/// What the scripts run: the scene as the task's command line names it.
#[derive(Clone, Debug)]
pub struct Job {
    pub name: String,
    /// A built-in name, or the absolute path of the scene file the scripts read.
    pub scene_arg: String,
    /// `OUT`, absolute.
    pub out: PathBuf,
    /// For a report or calibration: its plan (command line, runs,
    /// folders), with `out` and the scene absolute.
    pub share: Option<SharePlan>,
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

/// The options every kind of job shares, checked.
fn check_options(opts: &SlurmOptions) -> anyhow::Result<()> {
    if opts.shards == 0 {
        bail!("--shards = 0: give at least one shard");
    }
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
    Ok(())
}

/// A composite report's name (aliases resolved), if `spec` is one.
pub fn composite(spec: &str) -> Option<&'static str> {
    let name = super::report::ALIASES.iter().find(|(a, _)| *a == spec).map_or(spec, |(_, n)| *n);
    super::report::COMPOSITES.iter().find(|(n, _)| *n == name).map(|(n, _)| *n)
}

/// Resolves SCENE, checks the options and writes the three scripts into
/// `out/slurm/`; `kind` is [`Kind::Report`] for a composite whatever is
/// asked. Every refusal comes before anything is created.
pub fn prepare(spec: &str, out: Option<&Path>, kind: Kind, opts: &SlurmOptions) -> anyhow::Result<(Job, Scripts)> {
    if let (Some(c), Kind::Calibrate) = (composite(spec), kind) {
        bail!("--calibrate {spec}: `{c}` is a report of several runs, not a scene; give a scene to calibrate");
    }
    let kind = if composite(spec).is_some() { Kind::Report } else { kind };
    check_options(opts)?;
    if kind == Kind::Run {
        return prepare_run(spec, out, opts);
    }
    if opts.quick && kind != Kind::Report {
        bail!("--quick is an option of a report: give --report (or a composite such as fig1)");
    }
    // A scene file is read from its absolute path (the copy beside the
    // scripts, below).
    let file = Path::new(spec).is_file();
    let abs_spec = if file { std::path::absolute(spec)?.display().to_string() } else { spec.to_string() };
    let plan_of = |out: Option<&Path>| match kind {
        Kind::Calibrate => super::calibrate::share_plan(&abs_spec, &opts.sets, out),
        _ => super::report::share_plan(
            &abs_spec,
            &super::report::ReportOptions {
                out: out.map(Path::to_path_buf),
                quick: opts.quick,
                sets: opts.sets.clone(),
                ..Default::default()
            },
        ),
    };
    // The command's own checks and default folder, then the same plan with
    // that folder absolute (the scripts run from anywhere).
    let out = std::path::absolute(plan_of(out)?.out)?;
    let mut plan = plan_of(Some(&out))?;
    let tasks = plan.tasks();
    if opts.shards > tasks {
        bail!(
            "--shards {}: the {} runs of `{spec}` have {tasks} tasks in all; M can be 1 to {tasks}",
            opts.shards,
            plan.runs.len()
        );
    }
    plan.deal(opts.shards).map_err(|e| anyhow::anyhow!("--shards {}: {e}", opts.shards))?;
    let dir = out.join("slurm");
    std::fs::create_dir_all(dir.join("logs"))
        .with_context(|| format!("cannot create {}", dir.join("logs").display()))?;
    let name = composite(spec).map_or_else(|| plan.runs[plan.runs.len() - 1].name.clone(), str::to_string);
    if file {
        // The scene file beside the scripts, as it is (same name, so the
        // same runs; --set is applied by every command as given): a later
        // edit of the user's file cannot change what the shards compute.
        let copy = dir.join(Path::new(spec).file_name().context("the scene file's name")?);
        let text = std::fs::read(spec).with_context(|| format!("cannot read {spec}"))?;
        write_atomic(&copy, &text)?;
        plan.spec = copy.display().to_string();
    }
    let job = Job { name, scene_arg: plan.spec.clone(), out, share: Some(plan) };
    let scripts = write_scripts(&job, opts, tasks)?;
    Ok((job, scripts))
}

/// [`prepare`] of one scene's run.
fn prepare_run(spec: &str, out: Option<&Path>, opts: &SlurmOptions) -> anyhow::Result<(Job, Scripts)> {
    if opts.quick {
        bail!("--quick is an option of a report: give --report to shard `hardsoft report {spec} --quick`");
    }
    let (name, scene) = scenes::load_with(spec, &opts.sets)?;
    // The split every shard will compute: refused here, before any job is
    // queued, when M exceeds the scene's tasks.
    hardsoft_runner::shard::partition(&scene, opts.shards)
        .map_err(|e| anyhow::anyhow!("--shards {}: {e}", opts.shards))?;
    let tasks = hardsoft_runner::shard::tasks(&scene).len();
    let out = out.map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("runs").join(format!("{name}-slurm")));
    std::fs::create_dir_all(out.join("slurm").join("logs"))
        .with_context(|| format!("cannot create {}", out.join("slurm/logs").display()))?;
    let out = std::fs::canonicalize(&out).with_context(|| format!("cannot resolve {}", out.display()))?;
    let dir = out.join("slurm");
    let scene_arg = if Path::new(spec).is_file() || !opts.sets.is_empty() {
        // The resolved scene beside the scripts: a later edit of the
        // user's file cannot change what the shards of this run compute.
        let file = dir.join(format!("{name}.toml"));
        write_atomic(&file, scene.to_toml().as_bytes())?;
        file.display().to_string()
    } else {
        name.clone()
    };
    let job = Job { name, scene_arg, out, share: None };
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
        (
            &s.shards,
            match &job.share {
                Some(plan) => share_shards_script(job, plan, opts),
                None => shards_script(job, opts),
            },
        ),
        (
            &s.merge,
            match &job.share {
                Some(plan) => share_merge_script(job, plan, &plan.merges(opts.shards)?, opts),
                None => merge_script(job, opts),
            },
        ),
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
    quote(s)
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

/// The `#SBATCH` lines of a job array of `opts.shards` tasks, warned
/// before their time limit and requeueable, each logging to its own file.
fn array_directives(s: &mut String, job: &Job, opts: &SlurmOptions) {
    let _ = writeln!(s, "#SBATCH --job-name=hardsoft-{}", job.name);
    let _ = writeln!(s, "#SBATCH --array=1-{}", opts.shards);
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    let _ = writeln!(s, "#SBATCH --cpus-per-task={}", opts.cpus);
    common_directives(s, opts);
    let _ = writeln!(s, "#SBATCH --signal=TERM@{WARNING_S}");
    let _ = writeln!(s, "#SBATCH --requeue");
    let _ = writeln!(s, "#SBATCH --open-mode=append");
    let _ = writeln!(s, "#SBATCH --output={}/slurm/logs/shard-%a.out", job.out.display());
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
    array_directives(&mut s, job, opts);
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

/// The words of `plan`'s command line after `hardsoft`, for `sh`.
fn words(plan: &SharePlan) -> String {
    plan.argv().iter().map(|w| q(w)).collect::<Vec<_>>().join(" ")
}

/// What `plan` (of `job`) makes, for the scripts' comments.
fn what(job: &Job, plan: &SharePlan) -> String {
    let noun = if plan.command == "calibrate" { "calibration" } else { "report" };
    format!("the {noun} `{}` ({} runs)", job.name, plan.runs.len())
}

/// The array of a report or calibration: every task runs the command
/// with `--shard K/M`, on a restart too (it resumes its checkpointed runs
/// and skips its finished ones).
fn share_shards_script(job: &Job, plan: &SharePlan, opts: &SlurmOptions) -> String {
    let m = opts.shards;
    let out = job.out.display().to_string();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "#!/bin/bash\n\
         # {what} as {m} shards in a Slurm job array: the tasks of all its runs are\n\
         # dealt together by estimated cost, and task K runs\n\
         #   hardsoft {words} --shard K/{m}\n\
         # which writes its part of each run into {out}/{SHARDS_DIR}/K/<the run's folder\n\
         # under {out}>. {MERGE_SCRIPT} merges each run once every task has succeeded,\n\
         # then {does} ({SUBMIT_SCRIPT} submits both).\n\
         # {by}\n\
         #\n\
         # Shared filesystem: {out}, the scene and the hardsoft binary must be\n\
         # at these absolute paths on every compute node (a cluster's home or project\n\
         # filesystem). Nothing here names a host: the tasks run wherever Slurm puts them.\n\
         #\n\
         # Time limits and preemption: Slurm sends SIGTERM to the task's step {WARNING_S} s\n\
         # before the time limit (--signal); hardsoft then writes the checkpoints of the\n\
         # runs it is in into their shard folders and exits with status 143 (130 from\n\
         # earlier builds), and this script requeues its own task (scontrol requeue), at\n\
         # most HARDSOFT_MAX_REQUEUES times (default {max}). A task preempted or requeued\n\
         # by the scheduler gets the same SIGTERM. On every start the task runs the same\n\
         # command: it resumes each run of its share from its checkpoint, skips the runs\n\
         # it has finished, and starts the others. The merge waits with afterok on the\n\
         # whole array; a task that fails otherwise keeps it from running.",
        what = what(job, plan),
        words = words(plan),
        does = if plan.command == "calibrate" { "fits" } else { "renders the report" },
        by = written_by(),
        max = opts.max_requeues,
    );
    array_directives(&mut s, job, opts);
    let _ = writeln!(
        s,
        r#"
set -u
# The binary that wrote these scripts; HARDSOFT=/path/to/hardsoft overrides it.
HARDSOFT="${{HARDSOFT:-{bin}}}"
M={m}
K="${{SLURM_ARRAY_TASK_ID:?submit this script with sbatch: it is a job array}}"
MAX_REQUEUES="${{HARDSOFT_MAX_REQUEUES:-{max}}}"
# The engines' threads: the CPUs Slurm gave the task.
export RAYON_NUM_THREADS="${{SLURM_CPUS_PER_TASK:-{cpus}}}"

echo "hardsoft shard $K/$M of job ${{SLURM_ARRAY_JOB_ID:-?}} on $(hostname), start $((${{SLURM_RESTART_COUNT:-0}} + 1)), $(date -u +%FT%TZ)"
srun --ntasks=1 "$HARDSOFT" {words} --shard "$K/$M" --quiet
status=$?
case $status in
  0)
    exit 0
    ;;
  {stopped})
    # Stopped by a signal after writing the checkpoints.
    if [ "${{SLURM_RESTART_COUNT:-0}}" -ge "$MAX_REQUEUES" ]; then
      echo "shard $K/$M stopped with its checkpoints after $MAX_REQUEUES requeues: not requeued again;" \
        "continue it with: hardsoft {words} --shard $K/$M" >&2
      exit "$status"
    fi
    echo "shard $K/$M stopped with its checkpoints (status $status): requeueing it"
    scontrol requeue "${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}"
    exit 0
    ;;
  *)
    echo "shard $K/$M failed with status $status (see above); the merge will not run" >&2
    exit "$status"
    ;;
esac"#,
        bin = q(&opts.hardsoft.display().to_string()),
        words = words(plan),
        max = opts.max_requeues,
        cpus = opts.cpus,
        stopped = CHECKPOINTED_STATUSES.map(|c| c.to_string()).join("|"),
    );
    s
}

/// The merge of a report or calibration: one `hardsoft merge` per run
/// (each run's folder and exactly the shard folders that hold its tasks),
/// then the command without `--shard`.
fn share_merge_script(job: &Job, plan: &SharePlan, merges: &[Merge], opts: &SlurmOptions) -> String {
    let out = job.out.display().to_string();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "#!/bin/bash\n\
         # Merges each of the {n} runs of {what}\n\
         # from its shards into its folder under {out} (the folder a single\n\
         # `hardsoft run` writes, data files\n\
         # byte-identical), then runs the command without --shard, which finds the\n\
         # finished runs and only {does}. Submitted by {SUBMIT_SCRIPT} to start once\n\
         # every task of the array has succeeded (afterok). A run whose folder holds a\n\
         # finished run already (summary.json) is left alone, so running this again is\n\
         # harmless. `hardsoft merge` refuses missing, duplicated or mismatched shards\n\
         # and then writes nothing.\n\
         # {by}\n\
         # Shared filesystem: as for {SHARDS_SCRIPT}.",
        n = merges.len(),
        what = what(job, plan),
        does = if plan.command == "calibrate" { "fits (--force: again, if this runs again)" } else { "renders" },
        by = written_by(),
    );
    let _ = writeln!(s, "#SBATCH --job-name=hardsoft-{}-merge", job.name);
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    let _ = writeln!(s, "#SBATCH --cpus-per-task={}", opts.cpus);
    common_directives(&mut s, opts);
    let _ = writeln!(s, "#SBATCH --output={out}/slurm/logs/merge.out");
    let _ = writeln!(
        s,
        r#"
set -eu
HARDSOFT="${{HARDSOFT:-{bin}}}"
echo "hardsoft merge of {n} runs on $(hostname), $(date -u +%FT%TZ)"

# merge_run RUN_DIR SHARD_DIR...: the run's shards into RUN_DIR, unless it
# holds a finished run already.
merge_run() {{
  run="$1"
  shift
  if [ -f "$run/summary.json" ]; then
    echo "$run holds a finished run: left alone"
    return 0
  fi
  srun --ntasks=1 "$HARDSOFT" merge "$run" "$@"
}}
"#,
        bin = q(&opts.hardsoft.display().to_string()),
        n = merges.len(),
    );
    for m in merges {
        let shards: Vec<String> = m.shards.iter().map(|d| q(&d.display().to_string())).collect();
        let _ = writeln!(s, "merge_run {} {}", q(&m.dir.display().to_string()), shards.join(" "));
    }
    let force = if plan.command == "calibrate" { " --force" } else { "" };
    let _ = writeln!(
        s,
        "\n# Every run is finished: the command itself.\nsrun --ntasks=1 \"$HARDSOFT\" {}{force} --quiet",
        words(plan)
    );
    s
}

fn submit_script(job: &Job, opts: &SlurmOptions, scripts: &Scripts) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"#!/bin/bash
# Submits the {m} shards of {name} as a job array, then the merge,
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
        name = match &job.share {
            Some(plan) => what(job, plan),
            None => format!("the run `{}`", job.name),
        },
        by = written_by(),
        logs = q(&scripts.dir.join("logs").display().to_string()),
        shards = q(&scripts.shards.display().to_string()),
        merge = q(&scripts.merge.display().to_string()),
        merged = match &job.share {
            Some(_) => format!("the runs under {}, then the final command", job.out.display()),
            None => job.out.join(MERGED_DIR).display().to_string(),
        },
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
