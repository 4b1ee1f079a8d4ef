//! The cluster recipe of `tools/slurm` through a real Slurm: a throwaway single-node cluster
//! (`tools/slurm/local-cluster`), a 27-point planar sweep submitted as a 3-task array with its
//! dependent merge (`tools/slurm/submit`), one task cancelled while it runs and resubmitted, and
//! the merged `points.csv` and `pareto.csv` compared row for row with an unsharded run's.
//!
//! Skipped (with a message) where Slurm and munge are not installed, except where
//! `DEXPLORE_REQUIRE_SLURM=1` (as `.ci/run` sets), which turns the skip into a failure.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const GRID: &str = "q=0.1:10:3;r=0.1:10:3;s=0.1:10:3";
const SHARDS: usize = 3;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_dexplore")
}

fn tools() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/slurm")
}

fn tmp(tag: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("dexplore-slurm-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

/// A program on PATH or in /usr/sbin (where Debian puts the daemons).
fn found(program: &str) -> bool {
    let on_path =
        std::env::var_os("PATH").map(|p| std::env::split_paths(&p).any(|d| d.join(program).is_file())).unwrap_or(false);
    on_path || Path::new("/usr/sbin").join(program).is_file()
}

/// The local cluster of `tools/slurm/local-cluster`, held while the test runs and stopped
/// (SIGTERM, so that its own trap stops the daemons it started) when dropped.
struct Cluster {
    child: Child,
    conf: String,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let mut child = Command::new(tools().join("local-cluster"))
            .args(["--dir", dir.to_str().unwrap()])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start tools/slurm/local-cluster");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let Some(conf) = line.trim().strip_prefix("SLURM_CONF=").map(str::to_string) else {
            let status = child.wait().unwrap();
            panic!("the local cluster did not start ({status}); its logs are in {}/log", dir.display());
        };
        Cluster { child, conf }
    }

    /// A Slurm client command against this cluster.
    fn command(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn output(&self, program: &str, args: &[&str]) -> String {
        let out = self.command(program).args(args).output().unwrap();
        assert!(out.status.success(), "{program} {args:?}: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// A job's state from `scontrol show job` (finished jobs stay listed: MinJobAge is an hour).
    fn state(&self, job: &str) -> String {
        let text = self.output("scontrol", &["show", "job", job]);
        text.split_whitespace().find_map(|w| w.strip_prefix("JobState=")).unwrap_or("UNKNOWN").to_string()
    }

    /// `tools/slurm/submit` with these arguments: (array job, merge job).
    fn submit(&self, args: &[&str]) -> (String, String) {
        let out = self.command(tools().join("submit")).args(args).args(["--dexplore", bin()]).output().unwrap();
        assert!(out.status.success(), "submit {args:?}: {}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout);
        let get = |key: &str| {
            text.lines().find_map(|l| l.strip_prefix(key)).unwrap_or_else(|| panic!("no {key} in {text}")).to_string()
        };
        (get("array_job="), get("merge_job="))
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new("sh").args(["-c", &format!("kill -TERM {}", self.child.id())]).status();
        let end = Instant::now() + Duration::from_secs(60);
        while Instant::now() < end {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A job state after which nothing more happens to the job.
fn ended(state: &str) -> bool {
    !matches!(state, "PENDING" | "CONFIGURING" | "RUNNING" | "COMPLETING" | "REQUEUED" | "RESIZING" | "SUSPENDED")
}

/// Polls `done` every 50 ms until it holds, or fails the test after `limit` with `what`.
fn wait_for(limit: Duration, what: &str, mut done: impl FnMut() -> bool) {
    let end = Instant::now() + limit;
    while !done() {
        assert!(Instant::now() < end, "timed out after {limit:?} waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The rows of a CSV file by point id, without the wall-clock column; fails on a doubled id.
fn rows(file: &Path) -> BTreeMap<usize, String> {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let skip = head.iter().position(|h| *h == "seconds").unwrap();
    let id = head.iter().position(|h| *h == "id").unwrap();
    let mut out = BTreeMap::new();
    for l in lines {
        let fields: Vec<&str> = l.split(',').collect();
        let key: usize = fields[id].parse().unwrap();
        let row = fields.iter().enumerate().filter(|(i, _)| *i != skip).map(|(_, f)| *f).collect::<Vec<_>>().join(",");
        assert!(out.insert(key, row).is_none(), "point {key} twice in {}", file.display());
    }
    out
}

/// Data rows in a shard's points.csv so far (0 before the file exists).
fn finished(shard: &Path) -> usize {
    std::fs::read_to_string(shard.join("points.csv")).map(|t| t.lines().count().saturating_sub(1)).unwrap_or(0)
}

fn logs(out: &Path) -> String {
    let mut text = String::new();
    for e in std::fs::read_dir(out.join("logs")).into_iter().flatten().flatten() {
        text += &format!("--- {}\n{}", e.path().display(), std::fs::read_to_string(e.path()).unwrap_or_default());
    }
    text
}

#[test]
fn an_array_job_with_a_cancelled_task_merges_to_the_unsharded_front() {
    let missing: Vec<&str> = ["munged", "slurmctld", "slurmd", "sbatch", "squeue", "scontrol", "scancel", "sinfo"]
        .into_iter()
        .filter(|p| !found(p))
        .collect();
    if !missing.is_empty() {
        let msg = format!("Slurm not installed ({} not found): apt-get install slurm-wlm munge", missing.join(", "));
        assert!(std::env::var("DEXPLORE_REQUIRE_SLURM").as_deref() != Ok("1"), "{msg} (DEXPLORE_REQUIRE_SLURM=1)");
        eprintln!("skipped: {msg}");
        return;
    }

    // The unsharded run, outside Slurm.
    let reference = tmp("reference");
    let status = Command::new(bin())
        .args(["sweep", "--scenario", "planar-rrodm", "--grid", GRID, "--out", reference.to_str().unwrap()])
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let want_points = rows(&reference.join("points.csv"));
    let want_front = rows(&reference.join("pareto.csv"));
    assert_eq!(want_points.len(), 27);

    let cluster_dir = tmp("cluster");
    let cluster = Cluster::start(&cluster_dir);
    let out = tmp("sweep");
    let out_s = out.to_str().unwrap();
    let base = ["--scenario", "planar-rrodm", "--grid", GRID, "--shards", "3", "--out", out_s];

    // Bad requests are refused before anything is queued: more shards than values in the grid's
    // first dimension, a task out of range, --after without --tasks.
    for (extra, needle) in [
        (&["--shards", "4"][..], "at most 3 shards"),
        (&["--tasks", "3"][..], "outside 0-2"),
        (&["--after", "1"][..], "--after needs --tasks"),
        (&["--shards", "0"][..], "not a positive whole number"),
    ] {
        let out = cluster.command(tools().join("submit")).args(base).args(extra).args(["--dexplore", bin()]).output();
        let out = out.unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(needle), "{extra:?}: {err}");
    }
    assert!(cluster.output("squeue", &["-h", "-o", "%i"]).trim().is_empty(), "a refused request queued a job");
    assert!(!out.exists(), "a refused request wrote {out_s}");

    let (array, merge) = cluster.submit(&base);
    // Cancel task 1 while it runs, after its first points are written.
    let task = format!("{array}_1");
    let shard1 = out.join("shard-1");
    wait_for(Duration::from_secs(300), "task 1 to write a point", || {
        cluster.state(&task) == "RUNNING" && finished(&shard1) >= 1
    });
    cluster.output("scancel", &[&task]);
    wait_for(Duration::from_secs(60), "task 1 to end", || ended(&cluster.state(&task)));
    let kept = finished(&shard1);
    let owned = 9;
    assert!(kept < owned, "task 1 finished ({kept} points) before it could be cancelled: the fault was not tested");
    assert_eq!(cluster.state(&task), "CANCELLED");
    // The merge waits for every task to succeed: Slurm cancels it, and nothing is merged.
    wait_for(Duration::from_secs(300), "the first merge job to be cancelled", || ended(&cluster.state(&merge)));
    assert_eq!(cluster.state(&merge), "CANCELLED", "{}", logs(&out));
    assert!(!out.join("merged").exists());

    // The same script for task 1 alone, and a merge after it and the rest of the first array.
    let (again, merge2) = cluster.submit(&[&base[..], &["--tasks", "1", "--after", &array]].concat());
    wait_for(Duration::from_secs(600), "the second merge job", || ended(&cluster.state(&merge2)));
    assert_eq!(cluster.state(&merge2), "COMPLETED", "{}", logs(&out));
    for t in 0..SHARDS {
        assert_eq!(cluster.state(&format!("{array}_{t}")), if t == 1 { "CANCELLED" } else { "COMPLETED" });
    }
    assert_eq!(cluster.state(&format!("{again}_1")), "COMPLETED");
    eprintln!("task 1 cancelled after {kept} of {owned} points, resubmitted as {again}_1; merged by job {merge2}");

    // The resubmitted shard holds each of its points once, and the merge equals the unsharded run.
    let shard_rows = rows(&shard1.join("points.csv"));
    assert_eq!(shard_rows.len(), owned, "shard 1 after its resubmission");
    assert_eq!(rows(&out.join("merged/points.csv")), want_points);
    assert_eq!(rows(&out.join("merged/pareto.csv")), want_front);
    assert!(logs(&out).contains("shard 1/3"), "the task logs are where submit says");
    // Stopping the cluster stops the daemons it started, by their pids.
    let daemons: Vec<String> = ["munge/munged.pid", "slurmctld.pid", "slurmd.pid"]
        .iter()
        .map(|f| std::fs::read_to_string(cluster_dir.join(f)).unwrap().trim().to_string())
        .collect();
    drop(cluster);
    for pid in &daemons {
        let gone = std::fs::read_to_string(format!("/proc/{pid}/stat")).map_or(true, |s| s.contains(") Z "));
        assert!(gone, "daemon {pid} outlived the local cluster");
    }
    let _ = std::fs::remove_dir_all(&cluster_dir);
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&reference);
}
