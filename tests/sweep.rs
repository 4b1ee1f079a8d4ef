//! The weight sweep: SIGKILL and --resume, shards and merge, the Pareto front, bad input.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

const GRID: &str = "q=1:3:2;r=0.5:2:3";

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dexplore"))
}

fn tmp(tag: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("dexplore-sweep-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

fn run(args: &[&str]) {
    let out = bin().args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

/// The rows of points.csv without the wall-clock column, as a set.
fn rows(dir: &Path) -> BTreeSet<String> {
    let text = std::fs::read_to_string(dir.join("points.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let skip = head.iter().position(|h| *h == "seconds").unwrap();
    lines
        .map(|l| l.split(',').enumerate().filter(|(i, _)| *i != skip).map(|(_, f)| f).collect::<Vec<_>>().join(","))
        .collect()
}

static REFERENCE_SECONDS: std::sync::OnceLock<f64> = std::sync::OnceLock::new();

fn reference() -> &'static BTreeSet<String> {
    static REF: std::sync::OnceLock<BTreeSet<String>> = std::sync::OnceLock::new();
    REF.get_or_init(|| {
        let d = tmp("ref");
        let t = std::time::Instant::now();
        run(&["sweep", "--scenario", "planar-rrodm", "--grid", GRID, "--out", d.to_str().unwrap()]);
        REFERENCE_SECONDS.set(t.elapsed().as_secs_f64()).unwrap();
        let r = rows(&d);
        assert_eq!(r.len(), 6);
        r
    })
}

#[test]
fn a_sweep_killed_and_resumed_gives_the_same_points() {
    let want = reference();
    let full = *REFERENCE_SECONDS.get().expect("timed");
    let d = tmp("kill");
    let args = ["sweep", "--scenario", "planar-rrodm", "--grid", GRID, "--out", d.to_str().unwrap()];
    // Three SIGKILLs at random moments of a run, each followed by --resume; a cut row, a
    // half-written node file or a kill before any row at all must all leave a folder that
    // resumes to the same rows. The moments come from a fixed seed (DEXPLORE_TEST_SEED to
    // choose another), printed so that a failure can be replayed.
    let seed: u64 = std::env::var("DEXPLORE_TEST_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(20261216);
    eprintln!("kill moments from seed {seed} (DEXPLORE_TEST_SEED)");
    let mut state = seed | 1;
    let mut cut = Vec::new();
    for k in 0..3 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        // The last kill falls in the first 5 % of a run (start-up: sweep.json, the header).
        let wait = full * (state % 1000) as f64 / 1000.0 * if k == 2 { 0.05 } else { 1.0 };
        let mut cmd = bin();
        cmd.args(args);
        if k > 0 {
            cmd.arg("--resume");
        }
        let mut child = cmd.stderr(std::process::Stdio::null()).spawn().unwrap();
        std::thread::sleep(std::time::Duration::from_secs_f64(wait));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        cut.push((wait, if d.join("points.csv").exists() { rows(&d).len() } else { 0 }));
    }
    eprintln!("killed after (seconds, rows): {cut:?} of a {full:.2} s run");
    if d.join("sweep.json").exists() {
        // A second run without --resume refuses the folder.
        let out = bin().args(args).output().unwrap();
        assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--resume"));
        run(&[&args[..], &["--resume"]].concat());
    } else {
        run(&args);
    }
    assert_eq!(&rows(&d), want, "resumed after kills at {cut:?}");
    // Resuming the finished sweep solves nothing and keeps its time honest: the points' summed
    // solve time, not the 1 ms the resume took.
    run(&[&args[..], &["--resume"]].concat());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
    let text = std::fs::read_to_string(d.join("points.csv")).unwrap();
    let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = head.iter().position(|h| *h == "seconds").unwrap();
    let summed: f64 = text.lines().skip(1).map(|l| l.split(',').nth(col).unwrap().parse::<f64>().unwrap()).sum();
    let reported = summary["seconds"].as_f64().unwrap();
    assert!((reported - summed).abs() <= 1e-9 * summed.max(1.0), "{reported} vs {summed}");
}

#[test]
fn shards_merged_equal_the_unsharded_run() {
    let want = reference();
    let (a, b, m) = (tmp("s0"), tmp("s1"), tmp("merged"));
    run(&["sweep", "--scenario", "planar-rrodm", "--grid", GRID, "--shard", "0/2", "--out", a.to_str().unwrap()]);
    run(&["sweep", "--scenario", "planar-rrodm", "--grid", GRID, "--shard", "1/2", "--out", b.to_str().unwrap()]);
    assert!(rows(&a).len() + rows(&b).len() == 6 && !rows(&a).is_empty() && !rows(&b).is_empty());
    run(&["merge", "--out", m.to_str().unwrap(), a.to_str().unwrap(), b.to_str().unwrap()]);
    assert_eq!(&rows(&m), want);
    let bad = bin().args(["merge", "--out", tmp("m2").to_str().unwrap(), a.to_str().unwrap()]).output().unwrap();
    assert!(!bad.status.success(), "merging one of two shards must fail");
    // A shard cut short (as by a cancelled job) is named, and nothing is written.
    let cut = tmp("cut");
    std::fs::create_dir_all(&cut).unwrap();
    for f in ["sweep.json", "points.csv"] {
        std::fs::copy(b.join(f), cut.join(f)).unwrap();
    }
    let text = std::fs::read_to_string(cut.join("points.csv")).unwrap();
    let kept: Vec<&str> = text.lines().take(2).collect();
    std::fs::write(cut.join("points.csv"), kept.join("\n") + "\n").unwrap();
    let m3 = tmp("m3");
    let bad = bin().args(["merge", "--out", m3.to_str().unwrap(), a.to_str().unwrap(), cut.to_str().unwrap()]).output();
    let bad = bad.unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && err.contains(&format!("{} (shard 1/2) holds 1 of its 3 points", cut.display())),
        "{err}"
    );
    assert!(!m3.exists());
    // A shard given twice, and a shard of another grid, are named.
    let (a_s, m3_s) = (a.to_str().unwrap(), m3.to_str().unwrap());
    fails(&["merge", "--out", m3_s, a_s, a_s], &format!("{a_s}: shard 0/2 given twice"));
    let other = tmp("othergrid");
    run(&[
        "sweep",
        "--scenario",
        "planar-rrodm",
        "--grid",
        "q=1:3:2",
        "--shard",
        "1/2",
        "--out",
        other.to_str().unwrap(),
    ]);
    fails(
        &["merge", "--out", m3_s, a_s, other.to_str().unwrap()],
        &format!("{} is a shard of another sweep", other.display()),
    );
    assert!(!m3.exists());
    // A shard as the output (merge --out A A B) is refused and left whole, even with --force;
    // so is a second merge into the first one's folder without --force.
    let before = names(&a);
    for force in [false, true] {
        let mut args = vec!["merge", "--out", a.to_str().unwrap(), a.to_str().unwrap(), b.to_str().unwrap()];
        if force {
            args.insert(1, "--force");
        }
        let out = bin().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains("is or holds the input"), "{err}");
        assert_eq!(names(&a), before);
    }
    let again =
        bin().args(["merge", "--out", m.to_str().unwrap(), a.to_str().unwrap(), b.to_str().unwrap()]).output().unwrap();
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("add --force"));
    run(&["merge", "--force", "--out", m.to_str().unwrap(), a.to_str().unwrap(), b.to_str().unwrap()]);
    assert_eq!(&rows(&m), want);
}

/// The names in a folder and its sub-folders, sorted.
fn names(dir: &std::path::Path) -> Vec<String> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        v.push(e.file_name().to_string_lossy().into_owned());
        if e.path().is_dir() {
            v.extend(names(&e.path()).into_iter().map(|n| format!("{}/{n}", e.file_name().to_string_lossy())));
        }
    }
    v.sort();
    v
}

#[test]
fn the_pareto_front_holds_exactly_the_non_dominated_certified_points() {
    let d = tmp("pareto");
    run(&["sweep", "--scenario", "planar-rrodm", "--grid", "q=1:3:2;s=0.3:3:3", "--out", d.to_str().unwrap()]);
    let parse = |file: &str| -> Vec<(String, [f64; 3])> {
        let text = std::fs::read_to_string(d.join(file)).unwrap();
        let mut lines = text.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |k: &str| head.iter().position(|h| *h == k).unwrap();
        let (id, conv, cert) = (col("id"), col("converged"), col("certificate"));
        let obj = [col("track_rms"), col("torque_sq"), col("cond_m_mean")];
        lines
            .map(|l| l.split(',').collect::<Vec<_>>())
            .inspect(|f| {
                let c = f[cert];
                assert!(
                    c == "local minimum"
                        || c.starts_with("conjugate point at t = ")
                        || (c == "none" && f[conv] == "false"),
                    "certificate `{c}`"
                )
            })
            .filter(|f| f[conv] == "true" && f[cert] == "local minimum")
            .map(|f| (f[id].to_string(), obj.map(|k| f[k].parse::<f64>().unwrap())))
            .collect()
    };
    let all = parse("points.csv");
    let front: BTreeSet<String> = parse("pareto.csv").into_iter().map(|r| r.0).collect();
    // The summary reads back into its type and writes the same JSON (NaN objectives are null).
    let text = std::fs::read_to_string(d.join("summary.json")).unwrap();
    let summary: dexplore::commands::SweepSummary = serde_json::from_str(&text).unwrap();
    assert_eq!(serde_json::to_value(&summary).unwrap(), serde_json::from_str::<serde_json::Value>(&text).unwrap());
    assert_eq!(summary.front, front.len());
    // Both files read back into the library's row type, and that writes them again to the byte.
    for file in ["points.csv", "pareto.csv"] {
        let (head, points) = dexplore::commands::read_points(&d.join(file)).unwrap();
        let again = head.join(",") + "\n" + &points.iter().map(|p| p.line()).collect::<String>();
        assert_eq!(again, std::fs::read_to_string(d.join(file)).unwrap(), "{file}");
    }
    assert!(!front.is_empty());
    for (id, o) in &all {
        let dominated =
            all.iter().any(|(_, p)| p.iter().zip(o).all(|(a, b)| a <= b) && p.iter().zip(o).any(|(a, b)| a < b));
        assert_eq!(front.contains(id), !dominated, "point {id}");
    }
    for png in [
        "pareto_track_rms_torque_sq.png",
        "pareto_track_rms_cond_m_mean.png",
        "pareto_torque_sq_cond_m_mean.png",
        "summary.json",
    ] {
        assert!(d.join(png).exists(), "{png}");
    }
}

fn fails(args: &[&str], needle: &str) {
    let out = bin().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    let lines: Vec<&str> = err.lines().filter(|l| !l.contains("XDG_RUNTIME_DIR")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].contains(needle), "{args:?}: {}", lines[0]);
}

#[test]
fn bad_sweeps_are_refused() {
    let d = tmp("bad");
    let o = d.to_str().unwrap();
    fails(&["sweep", "--scenario", "planar-rrodm", "--grid", "q=1:2", "--out", o], "lo:hi:count");
    fails(&["sweep", "--scenario", "planar-rrodm", "--grid", "q=1:3:0", "--out", o], "empty range");
    fails(&["sweep", "--scenario", "planar-rrodm", "--grid", "q=3:1:4", "--out", o], "empty range");
    fails(&["sweep", "--scenario", "planar-rrodm", "--grid", "z=1:2:2", "--out", o], "unknown weight");
    fails(&["sweep", "--scenario", "planar-rrodm", "--grid", "q=1", "--shard", "2/2", "--out", o], "--shard");
    fails(&["sweep", "--scenario", "planar-rrokm-line-a", "--grid", "q=1", "--out", o], "RRODM scenario");
    // Points are dealt to shards by the first dimension: a shard that would own none is refused.
    fails(&["sweep", "--scenario", "planar-rrodm", "--grid", GRID, "--shard", "0/3", "--out", o], "at most 2 shards");
    // --check checks and plans without writing: (q = 1, 3) × (r = 0.5, 1, 2) in 2 shards of 3.
    let check =
        bin().args(["sweep", "--scenario", "planar-rrodm", "--grid", GRID, "--shard", "1/2", "--check"]).output();
    let check = check.unwrap();
    assert!(check.status.success(), "{}", String::from_utf8_lossy(&check.stderr));
    assert!(String::from_utf8_lossy(&check.stdout).contains("6 points in 2 shard(s) owning 3, 3 points"));
    fails(&["sweep", "--scenario", "planar-rrodm", "--grid", "q=1:3:0", "--check"], "empty range");
    assert!(!d.exists());
    // A folder holding another sweep.
    let other = tmp("other");
    run(&["sweep", "--scenario", "planar-rrodm", "--grid", "q=1", "--out", other.to_str().unwrap()]);
    fails(
        &["sweep", "--scenario", "planar-rrodm", "--grid", "q=1:2:2", "--resume", "--out", other.to_str().unwrap()],
        "holds another sweep",
    );
}

/// P is not convex: on REDIESTRO at S × 0.316 the default solve (the direct method's guess, then
/// Newton) lands on a certified minimum with P ≈ 50.1, while Newton from the S × 1 point's
/// solution reaches one with P ≈ 21.4. The sweep keeps the lower certified one, and says where
/// it came from; the default solve here is the same function `dexplore rrodm` runs.
#[test]
fn a_point_takes_its_neighbours_minimum_where_that_is_lower() {
    let d = tmp("neighbour");
    let s_low = 0.316227766016838;
    run(&["sweep", "--scenario", "rediestro-rrodm", "--grid", &format!("s={s_low},1"), "--out", d.to_str().unwrap()]);
    let (_, points) = dexplore::commands::read_points(&d.join("points.csv")).unwrap();
    let p = points.iter().find(|p| (p.multipliers[2] - s_low).abs() < 1e-9).expect("the S × 0.316 point");
    let sc = dexplore::scenario::builtin_scenario("rediestro-rrodm").unwrap();
    let mut o = dexplore::commands::rrodm_options(&sc, None).unwrap();
    o.weights = o.weights.scaled(1.0, 1.0, s_low, 1.0, 1.0);
    let alone = dexplore::commands::solve_rrodm(&sc, o, &dexplore::batch::CpuEvaluator::new()).unwrap();
    eprintln!("default solve P = {}, sweep P = {} from {}", alone.metrics.objective, p.objective, p.guess);
    assert_eq!(alone.certificate.describe(), "local minimum");
    assert_eq!(p.certificate, "local minimum");
    assert!(p.guess.starts_with("neighbour"), "{}", p.guess);
    assert!(p.objective < 0.5 * alone.metrics.objective, "{} against {}", p.objective, alone.metrics.objective);
}
