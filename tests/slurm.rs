//! A real Slurm on this machine: one node on localhost (munged, slurmctld
//! and slurmd started here from a `slurm.conf` in a temporary folder, and
//! stopped at the end, on failure too), and the scripts of `hardsoft slurm`
//! submitted to it unchanged: a 4-task array plus merge gives the folder a
//! single run writes; a shard stopped by SIGTERM in mid-run requeues
//! itself, resumes from its checkpoint, and the merge still runs and is
//! still identical.
//!
//! Needs Debian's `slurm-wlm` and `munge` and root (slurmd runs the jobs
//! as their users); skipped with a message otherwise, unless
//! `HARDSOFT_REQUIRE_SLURM=1` (which `.ci/test` sets), which turns the skip
//! into a failure.

mod common;

use common::{assert_same_folders, available, hardsoft_with, text};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Why Slurm cannot run here, if it cannot.
fn missing() -> Option<String> {
    let absent: Vec<&str> = ["sbatch", "scontrol", "slurmctld", "slurmd", "munged", "munge"]
        .into_iter()
        .filter(|b| !available(b))
        .collect();
    if !absent.is_empty() {
        return Some(format!("{} not found (Debian packages slurm-wlm and munge)", absent.join(", ")));
    }
    let root = Command::new("id").arg("-u").output().is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    (!root).then(|| "not root: slurmd must run as root".to_string())
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn hostname() -> String {
    let o = Command::new("hostname").arg("-s").output().unwrap();
    String::from_utf8_lossy(&o.stdout).trim().to_string()
}

/// A one-node Slurm for the length of a test. Dropping it stops the
/// daemons it started (by their pid files), munged only if it started it.
struct Cluster {
    dir: tempfile::TempDir,
    conf: PathBuf,
    munged_pid: Option<PathBuf>,
}

impl Cluster {
    fn start() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for sub in ["state", "spool"] {
            std::fs::create_dir_all(d.join(sub)).unwrap();
        }
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let host = hostname();
        let p = |f: &str| d.join(f).display().to_string();
        // Debian's Slurm 22.05 as one node: process tracking by parent pid
        // and no task plugin, so no cgroup set-up is needed.
        let conf = format!(
            "ClusterName=hardsoft-test\nSlurmctldHost={host}(127.0.0.1)\nSlurmUser=root\nSlurmdUser=root\n\
             AuthType=auth/munge\nCredType=cred/munge\nStateSaveLocation={}\nSlurmdSpoolDir={}\n\
             SlurmctldPidFile={}\nSlurmdPidFile={}\nSlurmctldPort={}\nSlurmdPort={}\n\
             ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nSelectType=select/cons_tres\n\
             SelectTypeParameters=CR_CPU\nSchedulerType=sched/backfill\nReturnToService=2\nMpiDefault=none\n\
             JobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
             SlurmctldLogFile={}\nSlurmdLogFile={}\n\
             NodeName=hstest NodeHostname={host} NodeAddr=127.0.0.1 CPUs={cpus} State=UNKNOWN\n\
             PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n",
            p("state"),
            p("spool"),
            p("slurmctld.pid"),
            p("slurmd.pid"),
            free_port(),
            free_port(),
            p("slurmctld.log"),
            p("slurmd.log"),
        );
        let conf_path = d.join("slurm.conf");
        std::fs::write(&conf_path, conf).unwrap();
        let mut cluster = Cluster { conf: conf_path, dir, munged_pid: None };
        cluster.munged_pid = start_munged();
        let conf = cluster.conf.display().to_string();
        run(Command::new("slurmctld").args(["-f", &conf]));
        run(Command::new("slurmd").args(["-f", &conf, "-N", "hstest"]));
        let t = Instant::now();
        loop {
            let o = cluster.cmd("sinfo").args(["-h", "-o", "%T"]).output().unwrap();
            if String::from_utf8_lossy(&o.stdout).trim() == "idle" {
                break;
            }
            assert!(t.elapsed() < Duration::from_secs(60), "the node did not come up: {}", cluster.logs());
            std::thread::sleep(Duration::from_millis(300));
        }
        cluster
    }

    /// A Slurm command against this cluster.
    fn cmd(&self, bin: &str) -> Command {
        let mut c = Command::new(bin);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn logs(&self) -> String {
        let read = |f: &str| std::fs::read_to_string(self.dir.path().join(f)).unwrap_or_default();
        format!("\n--- slurmctld.log\n{}\n--- slurmd.log\n{}", read("slurmctld.log"), read("slurmd.log"))
    }

    /// `scontrol show job ID` as `Key=Value` words.
    fn job(&self, id: &str) -> String {
        let o = self.cmd("scontrol").args(["show", "job", id]).output().unwrap();
        String::from_utf8_lossy(&o.stdout).into_owned()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for f in ["slurmd.pid", "slurmctld.pid"] {
            stop(&self.dir.path().join(f));
        }
        if let Some(p) = &self.munged_pid {
            stop(p);
        }
    }
}

/// SIGTERM to the daemon of a pid file, then wait for it to end (10 s).
fn stop(pid_file: &Path) {
    let Some(pid) = std::fs::read_to_string(pid_file).ok().and_then(|s| s.trim().parse::<i32>().ok()) else {
        return;
    };
    let _ = Command::new("kill").args(["-TERM", &pid.to_string()]).status();
    let t = Instant::now();
    while Path::new(&format!("/proc/{pid}")).exists() && t.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn run(c: &mut Command) {
    let o = c.output().unwrap();
    assert!(o.status.success(), "{c:?}: {}", text(&o));
}

/// munged as the `munge` user, unless one answers already; its pid file
/// when this started it.
fn start_munged() -> Option<PathBuf> {
    let works = || Command::new("sh").args(["-c", "munge -n | unmunge"]).output().is_ok_and(|o| o.status.success());
    if works() {
        return None;
    }
    run(Command::new("sh").args(["-c", "mkdir -p /run/munge && chown munge:munge /run/munge && chmod 755 /run/munge"]));
    if !Path::new("/etc/munge/munge.key").exists() {
        run(Command::new("runuser").args(["-u", "munge", "--", "mungekey", "--create"]));
    }
    run(Command::new("runuser").args(["-u", "munge", "--", "munged"]));
    let t = Instant::now();
    while !works() {
        assert!(t.elapsed() < Duration::from_secs(10), "munged does not answer");
        std::thread::sleep(Duration::from_millis(100));
    }
    Some(PathBuf::from("/run/munge/munged.pid"))
}

/// 2D, N = 400, 8 replicas, ED and MD: 16 tasks, 4 a shard.
fn gas(tau: f64, md_tau_c0: f64) -> String {
    common::scene(
        2,
        400,
        0.25,
        0.9,
        5,
        &format!(
            "replicas = 8\nengines = [\"ed\", \"md\"]\n[init]\nthermalize_collisions = 20\n[stop]\ntau = {tau}\n\
             [ed]\ntau_c0 = 0.05\n[md]\ntau_c0 = {md_tau_c0}\n[output]\nsamples = 40\n"
        ),
    )
}

/// `hardsoft slurm … --submit` into `out`: the array's and the merge's ids.
fn submit(cluster: &Cluster, dir: &Path, scene: &str, out: &str) -> (String, String) {
    submit_with(cluster, dir, &[scene], out)
}

/// [`submit`] with more words after `slurm` (`--calibrate`, `--quick`, …).
fn submit_with(cluster: &Cluster, dir: &Path, words: &[&str], out: &str) -> (String, String) {
    let args = [&["slurm"], words, &["--shards", "4", "--time", "00:10:00", "--out", out, "--submit"]].concat();
    let o = hardsoft_with(dir, &args, &[("SLURM_CONF", cluster.conf.display().to_string())]);
    assert!(o.status.success(), "hardsoft slurm --submit: {}{}", text(&o), cluster.logs());
    let said = text(&o);
    let id = |after: &str| {
        said.split(after)
            .nth(1)
            .and_then(|r| r.split([' ', ',']).next())
            .unwrap_or_else(|| panic!("{said}"))
            .to_string()
    };
    (id("shards job array "), id("merge job "))
}

/// Waits for the merge job to end and its folder to be written.
fn wait_for_merge(cluster: &Cluster, merge: &str, out: &Path, limit: Duration) {
    wait_for(cluster, merge, out, "merged/summary.json", limit);
}

/// Waits for the merge job to end and `out/file` to be written.
fn wait_for(cluster: &Cluster, merge: &str, out: &Path, file: &str, limit: Duration) {
    let t = Instant::now();
    loop {
        let job = cluster.job(merge);
        if job.contains("JobState=COMPLETED") && out.join(file).exists() {
            return;
        }
        let logs = || {
            let mut s = String::new();
            for e in std::fs::read_dir(out.join("slurm/logs")).unwrap() {
                let p = e.unwrap().path();
                s.push_str(&format!("\n--- {}\n{}", p.display(), std::fs::read_to_string(&p).unwrap_or_default()));
            }
            s
        };
        for bad in ["JobState=FAILED", "JobState=CANCELLED", "DependencyNeverSatisfied"] {
            assert!(!job.contains(bad), "the merge job: {job}{}{}", logs(), cluster.logs());
        }
        assert!(t.elapsed() < limit, "no merge after {limit:?}: {job}{}", logs());
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// The JSON fields a merged folder may differ in from a single run's:
/// where and how it ran (timing fields are left out by `untimed`).
const NOT_COMPARED: &[&str] = &["cpu", "simd", "merged_from", "command_line", "resumed_with"];

/// The pid of the hardsoft process running shard `k/m` (not the `srun`
/// that started it), once there is one.
fn shard_process(k: usize, m: usize, limit: Duration) -> i32 {
    let want = format!("{k}/{m}");
    let t = Instant::now();
    loop {
        for e in std::fs::read_dir("/proc").unwrap().flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else { continue };
            let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else { continue };
            let argv: Vec<String> = cmd.split(|&b| b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
            let is_hardsoft = argv.first().is_some_and(|a| a.ends_with("/hardsoft"));
            if is_hardsoft && argv.windows(2).any(|w| w[0] == "--shard" && w[1] == want) {
                return pid;
            }
        }
        assert!(t.elapsed() < limit, "shard {want} did not start within {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn slurm_array_merges_to_the_single_run_and_a_stopped_shard_resumes() {
    if let Some(why) = missing() {
        assert_ne!(std::env::var("HARDSOFT_REQUIRE_SLURM").as_deref(), Ok("1"), "HARDSOFT_REQUIRE_SLURM=1 but {why}");
        eprintln!("SKIPPED the Slurm test: {why}");
        return;
    }
    let cluster = Cluster::start();
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();

    // A 4-task array and its merge against one `hardsoft run`.
    std::fs::write(d.join("gas.toml"), gas(2.0, 0.05)).unwrap();
    let single = hardsoft_with(d, &["run", "gas.toml", "--out", "single", "--quiet"], &[]);
    assert!(single.status.success(), "{}", text(&single));
    let (_, merge) = submit(&cluster, d, "gas.toml", "array");
    wait_for_merge(&cluster, &merge, &d.join("array"), Duration::from_secs(180));
    let bytes = assert_same_folders(&d.join("single"), &d.join("array/merged"), "array + merge", NOT_COMPARED);
    assert!(bytes >= 8 * 3, "only {bytes} files compared byte for byte");

    // Shard 1 of a longer run (about 2 s of CPU each) gets SIGTERM in
    // mid-run, as the array's --signal sends it before a time limit: it
    // writes its checkpoint, exits 143 and requeues itself.
    std::fs::write(d.join("long.toml"), gas(10.0, 0.01)).unwrap();
    let single = hardsoft_with(d, &["run", "long.toml", "--out", "long-single", "--quiet"], &[]);
    assert!(single.status.success(), "{}", text(&single));
    let (array, merge) = submit(&cluster, d, "long.toml", "long");
    let pid = shard_process(1, 4, Duration::from_secs(60));
    std::thread::sleep(Duration::from_millis(500));
    run(Command::new("kill").args(["-TERM", &pid.to_string()]));
    // Slurm holds a requeued job back for about two minutes (128 s
    // measured with 22.05) before it may start again; the test lets it
    // start at once. The scripts do not depend on this.
    let task = format!("{array}_1");
    let t = Instant::now();
    let log = d.join("long/slurm/logs/shard-1.out");
    loop {
        let job = cluster.job(&task);
        if job.contains("JobState=PENDING") && job.contains("Reason=BeginTime") {
            run(cluster.cmd("scontrol").args(["update", &format!("JobId={task}"), "StartTime=now"]));
            break;
        }
        let said = std::fs::read_to_string(&log).unwrap_or_default();
        assert!(!said.contains("failed with status"), "shard 1 failed: {said}");
        assert!(
            !job.contains("JobState=COMPLETED") || said.contains("requeueing"),
            "shard 1 finished before the SIGTERM reached it: {said}"
        );
        assert!(t.elapsed() < Duration::from_secs(60), "shard 1 was not requeued: {job}\n{said}");
        std::thread::sleep(Duration::from_millis(200));
    }
    wait_for_merge(&cluster, &merge, &d.join("long"), Duration::from_secs(240));
    let said = std::fs::read_to_string(&log).unwrap();
    // 143 = 128 + SIGTERM; 130 from builds that report every stop as SIGINT's.
    assert!(
        said.contains("stopped with its checkpoint (status 143)")
            || said.contains("stopped with its checkpoint (status 130)"),
        "{said}"
    );
    assert!(said.contains("resuming shard 1/4 from its checkpoint"), "{said}");
    assert_same_folders(&d.join("long-single"), &d.join("long/merged"), "with a resumed shard", NOT_COMPARED);

    calibration_and_composite(&cluster, d);
}

/// A small calibration: 3D, N = 200, 4 replicas, two MD contact times,
/// four α: one MD run (8 tasks) and two ED runs (16 tasks each).
fn calibration_scene() -> String {
    let rest = "replicas = 4\nengines = [\"ed\", \"md\"]\n[init]\nthermalize_collisions = 20\n[stop]\ntau = 1.0\n\
                [md]\ntau_c0 = [0.1, 0.3]\nsteps_per_contact = 20\n[output]\nsamples = 20\n[calibrate]\n\
                alpha = [0.1, 0.3, 0.5, 1.0]\n";
    common::scene(3, 200, 0.25, 0.9, 5, rest)
}

/// A calibration (with a `--set`) and the quick composite report `fig1` as
/// 4-task arrays plus their merge jobs: the fit and the runs are those of
/// the command run in one process; the merge job run again changes nothing.
fn calibration_and_composite(cluster: &Cluster, d: &Path) {
    std::fs::write(d.join("cal.toml"), calibration_scene()).unwrap();
    let set = ["--set", "md.steps_per_contact=25"];
    // Both arrays at once (the cluster is idle between jobs otherwise),
    // and the direct commands while they run.
    let (_, cal_merge) = submit_with(cluster, d, &[&["cal.toml", "--calibrate"], &set[..]].concat(), "cal");
    let (_, fig1_merge) = submit_with(cluster, d, &["fig1", "--quick"], "fig1");
    let direct =
        hardsoft_with(d, &[&["calibrate", "cal.toml", "--out", "cal-direct", "--quiet"], &set[..]].concat(), &[]);
    assert!(direct.status.success(), "{}", text(&direct));
    let direct = hardsoft_with(d, &["report", "fig1", "--quick", "--out", "fig1-direct", "--quiet"], &[]);
    assert!(direct.status.success(), "{}", text(&direct));
    wait_for(cluster, &cal_merge, &d.join("cal"), "calibration.json", Duration::from_secs(120));
    for f in ["calibration.csv", "calibration.json"] {
        let (a, b) =
            (std::fs::read(d.join("cal-direct").join(f)).unwrap(), std::fs::read(d.join("cal").join(f)).unwrap());
        assert!(a == b, "{f} of the array differs from the direct calibration's");
    }
    let merge_script = std::fs::read_to_string(d.join("cal/slurm/merge.sbatch")).unwrap();
    let runs = ["md", "ed-tau_c0-0.1", "ed-tau_c0-0.3"];
    for run in runs {
        let (a, b) = (d.join("cal-direct/nu0.25-r0.9").join(run), d.join("cal/nu0.25-r0.9").join(run));
        let bytes = assert_same_folders(&a, &b, run, NOT_COMPARED);
        assert!(bytes >= 4, "{run}: only {bytes} files compared byte for byte");
        assert!(merge_script.contains(&format!("merge_run {} ", b.canonicalize().unwrap().display())), "{run}");
    }
    assert_eq!(merge_script.matches("\nmerge_run ").count(), runs.len(), "{merge_script}");
    // The merge job again (as a requeue or a user would): every run is
    // left alone and the fit is the same.
    let again = d.join("cal/slurm/merge.sbatch");
    let o = cluster.cmd("sbatch").args(["--wait", "--parsable"]).arg(&again).output().unwrap();
    assert!(o.status.success(), "merge.sbatch again: {}", text(&o));
    let log = std::fs::read_to_string(d.join("cal/slurm/logs/merge.out")).unwrap();
    assert_eq!(log.matches("holds a finished run: left alone").count(), runs.len(), "{log}");
    let csv = std::fs::read(d.join("cal/calibration.csv")).unwrap();
    assert!(csv == std::fs::read(d.join("cal-direct/calibration.csv")).unwrap(), "the second fit differs");

    // fig1 --quick: five runs (one with two replicas), six tasks.
    wait_for(cluster, &fig1_merge, &d.join("fig1"), "report.md", Duration::from_secs(120));
    for run in report_runs("fig1") {
        let (a, b) = (d.join("fig1-direct/runs").join(run), d.join("fig1/runs").join(run));
        assert_same_folders(&a, &b, run, NOT_COMPARED);
    }
    // The page rendered from the merged runs has the direct page's sections.
    let headings = |dir: &str| -> Vec<String> {
        let page = std::fs::read_to_string(d.join(dir).join("report.md")).unwrap();
        page.lines().filter(|l| l.starts_with("## ")).map(String::from).collect()
    };
    assert_eq!(headings("fig1-direct"), headings("fig1"));
}

/// The runs of a composite report.
fn report_runs(name: &str) -> Vec<&'static str> {
    match name {
        "fig1" => vec!["fig1-r0.99", "fig1-r0.95", "fig1-r0.9", "fig1-r0.8", "fig1-saturation"],
        _ => unreachable!(),
    }
}

/// Without a Slurm: `slurm --help` documents every option; the scripts
/// are valid bash, carry the options, name every path absolutely and no
/// host (they run unchanged on a multi-node cluster); more shards than
/// tasks are refused with the task count before anything is written.
#[test]
fn the_scripts_carry_the_options_and_name_no_host() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let help = text(&hardsoft_with(d, &["slurm", "--help"], &[]));
    for opt in
        ["--shards <M>", "--partition <P>", "--time <HH:MM:SS>", "--cpus <C>", "--out <DIR>", "--hardsoft <PATH>"]
            .iter()
            .chain(&["--max-requeues <N>", "--submit", "shared"])
    {
        assert!(help.contains(opt), "`slurm --help` does not document {opt}:\n{help}");
    }
    std::fs::write(d.join("gas.toml"), gas(1.0, 0.05)).unwrap();
    for opt in ["--report", "--calibrate", "--quick", "--set <KEY=VALUE>"] {
        assert!(help.contains(opt), "`slurm --help` does not document {opt}:\n{help}");
    }
    let o = hardsoft_with(d, &["slurm", "gas.toml", "--shards", "17", "--out", "too-many"], &[]);
    assert!(!o.status.success() && text(&o).contains("the scene has 16 tasks"), "{}", text(&o));
    assert!(!d.join("too-many").exists(), "a refused slurm command left a folder");
    let args = ["slurm", "gas.toml", "--shards", "4", "--partition", "long", "--time", "1-00:00:00", "--cpus", "3"];
    let o = hardsoft_with(d, &[&args[..], &["--out", "job"]].concat(), &[]);
    assert!(o.status.success(), "{}", text(&o));
    let host = hostname();
    let slurm = d.join("job/slurm");
    for f in ["shards.sbatch", "merge.sbatch", "submit.sh"] {
        let script = std::fs::read_to_string(slurm.join(f)).unwrap();
        run(Command::new("bash").arg("-n").arg(slurm.join(f)));
        for word in ["localhost", "127.0.0.1", host.as_str()] {
            assert!(!script.contains(word), "{f} names the host ({word}):\n{script}");
        }
        assert!(script.contains("# Shared filesystem") || f == "submit.sh", "{f} does not say it needs one");
    }
    let shards = std::fs::read_to_string(slurm.join("shards.sbatch")).unwrap();
    for line in [
        "#SBATCH --array=1-4",
        "#SBATCH --partition=long",
        "#SBATCH --time=1-00:00:00",
        "#SBATCH --cpus-per-task=3",
        "#SBATCH --signal=TERM@120",
        "scontrol requeue",
        "run --resume",
        "--shard \"$K/$M\"",
    ] {
        assert!(shards.contains(line), "shards.sbatch lacks `{line}`:\n{shards}");
    }
    let scene_copy = slurm.join("gas.toml").canonicalize().unwrap();
    assert!(shards.contains(&format!("SCENE={}", scene_copy.display())), "{shards}");
    let bin = Path::new(env!("CARGO_BIN_EXE_hardsoft")).canonicalize().unwrap();
    assert!(shards.contains(&format!("HARDSOFT=\"${{HARDSOFT:-{}}}\"", bin.display())), "{shards}");
    let submit = std::fs::read_to_string(slurm.join("submit.sh")).unwrap();
    assert!(submit.contains("--dependency=afterok:\"$array\"") && submit.contains("--parsable"), "{submit}");
    let merge = std::fs::read_to_string(slurm.join("merge.sbatch")).unwrap();
    assert!(merge.contains("merge \"$OUT/merged\""), "{merge}");

    // A calibration and a composite: bad input refused before any folder.
    std::fs::write(d.join("cal.toml"), calibration_scene()).unwrap();
    for (args, says) in [
        (&["cal.toml", "--calibrate", "--shards", "41"][..], "have 40 tasks in all; M can be 1 to 40"),
        (&["cal.toml", "--calibrate", "--shards", "4", "--set", "md.steps_per_contact=-1"], "steps_per_contact"),
        (&["cal.toml", "--calibrate", "--shards", "4", "--quick"], "--quick is an option of a report"),
        (&["gas.toml", "--shards", "4", "--quick"], "--quick is an option of a report"),
        (&["fig1", "--quick", "--shards", "7"], "have 6 tasks in all; M can be 1 to 6"),
        (&["fig2", "--calibrate", "--shards", "2"], "`fig2` is a report of several runs, not a scene"),
    ] {
        let o = hardsoft_with(d, &[&["slurm"], args, &["--out", "refused"]].concat(), &[]);
        assert!(!o.status.success() && text(&o).contains(says), "{args:?}: {}", text(&o));
        assert!(!d.join("refused").exists(), "{args:?} left a folder");
    }
    // The merge script names exactly the folders `--shard` fills and the
    // merge commands it prints, and every command line keeps --quick and --set.
    let out = d.canonicalize().unwrap().join("f1");
    let o = hardsoft_with(
        d,
        &["slurm", "fig1", "--quick", "--set", "seed=3", "--shards", "4", "--out", &out.display().to_string()],
        &[],
    );
    assert!(o.status.success(), "{}", text(&o));
    let o = hardsoft_with(
        d,
        &[
            "report",
            "fig1",
            "--quick",
            "--set",
            "seed=3",
            "--out",
            &out.display().to_string(),
            "--shard",
            "1/4",
            "--quiet",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", text(&o));
    let said = text(&o);
    let printed: Vec<&str> = said.lines().filter_map(|l| l.trim().strip_prefix("hardsoft merge ")).collect();
    let merge = std::fs::read_to_string(out.join("slurm/merge.sbatch")).unwrap();
    let scripted: Vec<&str> = merge.lines().filter_map(|l| l.strip_prefix("merge_run ")).collect();
    assert_eq!(printed, scripted);
    assert_eq!(scripted.len(), 5, "{merge}");
    let then = format!("hardsoft report fig1 --out {} --quick --set seed=3", out.display());
    assert!(said.contains(&then), "{said}");
    assert!(merge.contains(&format!("\"$HARDSOFT\" {} --quiet", then.trim_start_matches("hardsoft "))), "{merge}");
    let shards = std::fs::read_to_string(out.join("slurm/shards.sbatch")).unwrap();
    assert!(
        shards.contains(&format!("\"$HARDSOFT\" {} --shard \"$K/$M\"", then.trim_start_matches("hardsoft "))),
        "{shards}"
    );
    for f in ["shards.sbatch", "merge.sbatch", "submit.sh"] {
        run(Command::new("bash").arg("-n").arg(out.join("slurm").join(f)));
    }
}
