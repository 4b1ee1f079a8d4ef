//! Bad input through the real binary: a one-line error and a non-zero exit, never a panic.

mod common;

use common::data;
use std::process::Command;

fn dexplore(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dexplore")).args(args).output().expect("run dexplore");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// Asserts a clean failure whose one-line message contains `needle`.
fn fails_with(args: &[&str], needle: &str) {
    let (code, stdout, stderr) = dexplore(args);
    assert!(code != 0 && code != 101, "{args:?}: exit {code}, stderr {stderr}");
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    assert!(stdout.is_empty(), "{args:?} printed to stdout: {stdout}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.contains("XDG_RUNTIME_DIR")).collect();
    assert_eq!(lines.len(), 1, "{args:?}: expected one line, got {stderr:?}");
    assert!(lines[0].starts_with("error: "), "{args:?}: {}", lines[0]);
    assert!(lines[0].contains(needle), "{args:?}: `{}` does not mention `{needle}`", lines[0]);
}

#[test]
fn measures_prints_the_spec_json() {
    let (code, stdout, _) =
        dexplore(&["measures", "--robot", "planar3", "--q-deg", "-35,135,-135", "--qdot-rad", "0.1,0.2,-0.3"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for key in [
        "q",
        "position",
        "rotation",
        "jacobian",
        "singular_values",
        "m1",
        "m2",
        "m3",
        "m4",
        "mass_matrix",
        "cond_m",
        "dci",
        "gravity",
        "bias",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["position"].as_array().unwrap().len(), 2);
    assert_eq!(v["jacobian"].as_array().unwrap().len(), 2);
}

#[test]
fn measures_at_a_singularity_writes_null_condition_number() {
    let (code, stdout, _) = dexplore(&["measures", "--robot", "planar3", "--q-rad", "0,0,0"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(v["m2"].is_null(), "M2 at a singularity is +inf, written null");
    assert!(v["m1"].as_f64().unwrap().abs() < 1e-12);
    assert_eq!(v["m3"].as_f64().unwrap(), 0.0);
    assert!(v["m4"].as_f64().unwrap().abs() < 1e-12);
}

#[test]
fn robots_lists_the_builtins() {
    let (code, stdout, _) = dexplore(&["robots"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("planar3") && stdout.contains("rediestro"));
}

#[test]
fn unknown_robot() {
    fails_with(&["measures", "--robot", "puma9000", "--q-deg", "0,0,0"], "unknown robot `puma9000`");
}

#[test]
fn wrong_number_of_joint_values() {
    fails_with(&["measures", "--robot", "rediestro", "--q-deg", "0,1,2"], "expected 7 values, got 3");
}

#[test]
fn nan_joint_value() {
    fails_with(&["measures", "--robot", "planar3", "--q-rad", "0,nan,1"], "NaN");
    fails_with(&["measures", "--robot", "planar3", "--q-rad", "0,x,1"], "not a number");
}

#[test]
fn missing_joint_values() {
    fails_with(&["measures", "--robot", "planar3"], "--q-deg or --q-rad");
}

#[test]
fn malformed_toml() {
    fails_with(&["measures", "--robot", data("bad_syntax.toml").to_str().unwrap(), "--q-rad", "0"], "bad_syntax.toml");
    fails_with(&["measures", "--robot", data("bad_unknown_key.toml").to_str().unwrap(), "--q-rad", "0"], "alpah");
}

/// Found by fuzzing (fuzz/fuzz_targets/urdf.rs): an unbound namespace prefix made the XML
/// reader under urdf-rs panic; it is a one-line error naming the file.
#[test]
fn urdf_with_an_unbound_namespace_prefix() {
    let file = data("fuzz_unbound_prefix.urdf");
    fails_with(&["measures", "--robot", file.to_str().unwrap(), "--q-rad", "0"], "malformed XML");
    fails_with(&["measures", "--robot", file.to_str().unwrap(), "--q-rad", "0"], "fuzz_unbound_prefix.urdf");
}

#[test]
fn urdf_with_a_loop() {
    fails_with(&["measures", "--robot", data("bad_loop.urdf").to_str().unwrap(), "--q-rad", "0,0"], "loop");
}

#[test]
fn urdf_with_an_unknown_joint_type() {
    fails_with(&["measures", "--robot", data("bad_joint_type.urdf").to_str().unwrap(), "--q-rad", "0"], "ballsocket");
}

#[test]
fn tip_link_that_does_not_exist() {
    fails_with(
        &["measures", "--robot", data("planar3.urdf").to_str().unwrap(), "--tip", "hand", "--q-rad", "0,0,0"],
        "tip link `hand` does not exist",
    );
}

#[test]
fn unknown_flag_is_one_line() {
    fails_with(&["measures", "--robot", "planar3", "--q-deg", "0,0,0", "--frobnicate"], "frobnicate");
}

#[test]
fn map_with_a_bad_cell_size() {
    let out = std::env::temp_dir().join(format!("dexplore-map-bad-{}", std::process::id()));
    let o = out.to_str().unwrap();
    fails_with(&["map", "--robot", "rediestro", "--cell", "0", "--out", o, "--backend", "cpu"], "positive");
    fails_with(&["map", "--robot", "rediestro", "--cell", "-0.05", "--out", o, "--backend", "cpu"], "positive");
    fails_with(&["map", "--robot", "rediestro", "--cell", "0.00001", "--out", o, "--backend", "cpu"], "would need");
    assert!(!out.exists(), "nothing may be left behind");
}

#[test]
fn gpu_backend_without_an_adapter() {
    // Point the Vulkan loader at no driver: no adapter exists.
    let out = std::env::temp_dir().join(format!("dexplore-map-noadapter-{}", std::process::id()));
    let res = Command::new(env!("CARGO_BIN_EXE_dexplore"))
        .args(["map", "--robot", "planar3", "--cell", "0.5", "--backend", "gpu", "--out", out.to_str().unwrap()])
        .env("VK_ICD_FILENAMES", "/nonexistent.json")
        .env("VK_DRIVER_FILES", "/nonexistent.json")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&res.stderr);
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.contains("XDG_RUNTIME_DIR")).collect();
    assert!(!res.status.success());
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(lines[0].contains("no GPU adapter"), "{stderr}");
    assert!(!out.exists());
    // auto falls back to the CPU and says so.
    let res = Command::new(env!("CARGO_BIN_EXE_dexplore"))
        .args([
            "map",
            "--robot",
            "planar3",
            "--cell",
            "0.5",
            "--phi-samples",
            "8",
            "--backend",
            "auto",
            "--out",
            out.to_str().unwrap(),
        ])
        .env("VK_ICD_FILENAMES", "/nonexistent.json")
        .env("VK_DRIVER_FILES", "/nonexistent.json")
        .output()
        .unwrap();
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    assert!(String::from_utf8_lossy(&res.stderr).contains("batch backend: cpu"));
    assert!(out.join("map.csv").exists());
    std::fs::remove_dir_all(&out).ok();
}

fn temp_out(tag: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("dexplore-{tag}-{}", std::process::id()))
}

#[test]
fn rrokm_writes_the_spec_outputs() {
    let out = temp_out("rrokm-ok");
    let (code, _, stderr) = dexplore(&[
        "rrokm",
        "--scenario",
        "planar-rrokm-line-b",
        "--samples",
        "21",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for col in ["t", "q_1", "q_3", "x_1", "x_2", "xdes_1", "xdes_2", "m1", "m2", "m3", "m4"] {
        assert!(header.contains(&col), "missing column {col}");
    }
    assert_eq!(csv.lines().count(), 22);
    // No NaN anywhere: samples at rest (0/0 relative errors) are left out of perturbation.csv.
    let pert = std::fs::read_to_string(out.join("perturbation.csv")).unwrap();
    assert!(!pert.to_lowercase().contains("nan") && pert.lines().count() >= 2, "{pert}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(summary["iterations_total"].as_u64().unwrap() > 0);
    for png in ["configurations.png", "joints.png", "cond_j.png", "perturbation.png"] {
        assert!(out.join(png).exists(), "{png}");
    }
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn rrokm_path_out_of_reach_names_the_sample_and_the_distance() {
    let out = temp_out("reach");
    fails_with(
        &[
            "rrokm",
            "--scenario",
            data("out_of_reach.toml").to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ],
        "out of reach at sample 38 (t = 0.7600 s)",
    );
    fails_with(
        &[
            "rrokm",
            "--scenario",
            data("out_of_reach.toml").to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ],
        "m beyond the arm's reach",
    );
    assert!(!out.exists(), "nothing half-written");
}

#[test]
fn scenario_with_an_unknown_key() {
    let out = temp_out("badkey");
    fails_with(
        &["rrokm", "--scenario", data("bad_scenario_key.toml").to_str().unwrap(), "--out", out.to_str().unwrap()],
        "speeed",
    );
    assert!(!out.exists());
}

#[test]
fn sample_count_of_zero() {
    let out = temp_out("zero");
    fails_with(
        &["rrokm", "--scenario", "planar-rrokm-line-a", "--samples", "0", "--out", out.to_str().unwrap()],
        "sample count of 0",
    );
    fails_with(
        &[
            "local",
            "--scenario",
            "planar-rrokm-line-a",
            "--method",
            "dls",
            "--samples",
            "0",
            "--out",
            out.to_str().unwrap(),
        ],
        "sample count of 0",
    );
    assert!(!out.exists());
}

#[test]
fn unknown_scenario_and_method() {
    let out = temp_out("unknown");
    fails_with(&["rrokm", "--scenario", "nowhere", "--out", out.to_str().unwrap()], "not a built-in");
    fails_with(
        &["local", "--scenario", "planar-rrokm-line-a", "--method", "magic", "--out", out.to_str().unwrap()],
        "`magic` is not one of",
    );
    assert!(!out.exists());
}

#[test]
fn rrodm_indefinite_weight() {
    let out = temp_out("indef");
    fails_with(
        &["rrodm", "--scenario", data("rrodm_indefinite.toml").to_str().unwrap(), "--out", out.to_str().unwrap()],
        "weight R: must be positive definite; entry 2 is -0.002",
    );
    fails_with(
        &["rrodm", "--scenario", "planar-rrodm", "--q-scale", "-1", "--out", out.to_str().unwrap()],
        "--q-scale",
    );
    assert!(!out.exists());
}

#[test]
fn rrodm_node_count_of_one() {
    let out = temp_out("nodes");
    fails_with(
        &["rrodm", "--scenario", "planar-rrodm", "--samples", "1", "--out", out.to_str().unwrap()],
        "a node count of 1",
    );
    assert!(!out.exists());
}

#[test]
fn rrodm_node_count_of_two_and_zero_substeps() {
    let out = temp_out("nodes2");
    fails_with(
        &["rrodm", "--scenario", "planar-rrodm", "--samples", "2", "--out", out.to_str().unwrap()],
        "a node count of 2: need 3 to",
    );
    let base = std::fs::read_to_string(data("rrodm_indefinite.toml")).unwrap().replace("-0.002", "0.002");
    for (edit, needle) in [
        (base.replace("[rrodm]", "[rrodm]\nsubsteps = 0"), "substeps = 0"),
        (base.replace("samples = 11", "samples = 2"), "a node count of 2: need 3 to"),
    ] {
        let file = std::env::temp_dir().join(format!("dexplore-bad-rrodm-{}.toml", std::process::id()));
        std::fs::write(&file, edit).unwrap();
        fails_with(&["rrodm", "--scenario", file.to_str().unwrap(), "--out", out.to_str().unwrap()], needle);
        std::fs::remove_file(&file).ok();
    }
    assert!(!out.exists());
}

#[test]
fn rrodm_that_newton_cannot_solve_reports_the_residual() {
    let out = temp_out("unsolvable");
    fails_with(
        &["rrodm", "--scenario", data("rrodm_unsolvable.toml").to_str().unwrap(), "--out", out.to_str().unwrap()],
        "did not converge after 2 iterations: residual",
    );
    assert!(!out.exists(), "nothing half-written");
}

#[test]
fn rrodm_with_weights_too_stiff_for_the_arm_names_r_and_the_factor() {
    let out = temp_out("too-stiff");
    let (code, _, stderr) = dexplore(&[
        "rrodm",
        "--scenario",
        data("rrodm_too_stiff.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains("too stiff") && stderr.contains("raise R"), "{stderr}");
    assert!(stderr.contains("shooting segments (at most 400)"), "{stderr}");
    // The rate against the scaling law from another run: with R = 0.02 the iiwa's fastest mode
    // grows at about 400/s (measured), so with R 10⁵ times smaller at about 400 · 10^(5/4) ≈ 7100/s.
    let rate: f64 = stderr
        .split("growing at ")
        .nth(1)
        .and_then(|t| t.split("/s").next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no rate in {stderr}"));
    assert!((3500.0..14000.0).contains(&rate), "rate {rate}/s");
    assert!(!out.exists(), "nothing half-written");
}

#[test]
fn rrodm_writes_the_spec_outputs() {
    let out = temp_out("rrodm-ok");
    let (code, _, stderr) = dexplore(&["rrodm", "--scenario", "planar-rrodm", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for col in ["t", "q_1", "x_1", "xdes_2", "m1", "m4", "qdot_1", "qdot_3", "tau_1", "tau_3", "dci", "cond_m"] {
        assert!(header.contains(&col), "missing column {col}");
    }
    // summary.json reads back into its type, and that writes the same file again.
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let summary: dexplore::commands::RrodmSummary = serde_json::from_str(&text).unwrap();
    assert_eq!(serde_json::to_value(&summary).unwrap(), serde_json::from_str::<serde_json::Value>(&text).unwrap());
    assert!(summary.residual.unwrap() <= 1e-10, "{:?}", summary.residual);
    assert_eq!(summary.iterations, summary.residuals.len() - 1);
    assert_eq!(summary.samples, csv.lines().count() - 1);
    for png in ["configurations.png", "tracking_error.png", "torques.png", "dci.png", "cond_m.png", "perturbation.png"]
    {
        assert!(out.join(png).exists(), "{png}");
    }
    std::fs::remove_dir_all(&out).ok();
}

/// A fast command that writes a results folder (RROKM, 21 samples).
fn rrokm_into(out: &std::path::Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec!["rrokm", "--scenario", "planar-rrokm-line-b", "--samples", "21", "--backend", "cpu"];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    dexplore(&args)
}

/// The names in a folder, sorted.
fn names(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

/// Hidden staging folders left beside `out`.
fn partials(out: &std::path::Path) -> Vec<String> {
    let name = out.file_name().unwrap().to_string_lossy().into_owned();
    names(out.parent().unwrap()).into_iter().filter(|n| n.starts_with(&format!(".{name}.partial-"))).collect()
}

#[test]
fn a_folder_that_is_not_an_earlier_output_is_never_replaced() {
    let root = temp_out("outsafety");
    let _ = std::fs::remove_dir_all(&root);
    // A user's folder with their own files: refused, untouched.
    let photos = root.join("photos");
    std::fs::create_dir_all(&photos).unwrap();
    std::fs::write(photos.join("notes.txt"), "mine").unwrap();
    for force in [false, true] {
        let extra: &[&str] = if force { &["--force"] } else { &[] };
        let (code, _, stderr) = rrokm_into(&photos, extra);
        assert!(code == 1 && stderr.contains("is not empty and is not a dexplore output"), "{code} {stderr}");
        assert_eq!(names(&photos), ["notes.txt"]);
    }
    // An earlier rrokm output: refused without --force, replaced (atomically) with it.
    let out = root.join("run");
    assert_eq!(rrokm_into(&out, &[]).0, 0);
    let before = std::fs::read_to_string(out.join("summary.json")).unwrap();
    std::fs::write(out.join("extra.txt"), "x").unwrap();
    let (code, _, stderr) = rrokm_into(&out, &[]);
    assert!(code == 1 && stderr.contains("add --force"), "{code} {stderr}");
    assert!(out.join("extra.txt").exists() && std::fs::read_to_string(out.join("summary.json")).unwrap() == before);
    let (code, _, stderr) = rrokm_into(&out, &["--force"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(!out.join("extra.txt").exists() && out.join("trajectory.csv").exists());
    // Another command's output is not replaced, even with --force.
    let (code, _, stderr) = dexplore(&[
        "local",
        "--scenario",
        "planar-rrokm-line-b",
        "--method",
        "pinv",
        "--samples",
        "21",
        "--backend",
        "cpu",
        "--force",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(code == 1 && stderr.contains("holds a `rrokm` output"), "{code} {stderr}");
    // An output that holds the scenario it reads is refused.
    let scenario = out.join("scenario.toml");
    std::fs::write(
        &scenario,
        "name = \"short\"\nrobot = \"planar3\"\nsamples = 11\n[path]\nkind = \"line\"\nfrom = [1.0, 0.0]\nto = [1.5, 0.5]\n",
    )
    .unwrap();
    let (code, _, stderr) = dexplore(&[
        "rrokm",
        "--scenario",
        scenario.to_str().unwrap(),
        "--backend",
        "cpu",
        "--force",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(code == 1 && stderr.contains("holds the input"), "{code} {stderr}");
    assert!(scenario.exists());
    // A symbolic link is refused and stays a link.
    let empty = root.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let link = root.join("link");
    std::os::unix::fs::symlink(&empty, &link).unwrap();
    let (code, _, stderr) = rrokm_into(&link, &["--force"]);
    assert!(code == 1 && stderr.contains("symbolic link"), "{code} {stderr}");
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink() && names(&empty).is_empty());
    // An empty folder is filled.
    assert_eq!(rrokm_into(&empty, &[]).0, 0);
    assert!(empty.join("trajectory.csv").exists());
    // A partial reproduce (--only) does not replace an earlier report without --force.
    let report = root.join("report");
    for (extra, ok) in [(None, true), (None, false), (Some("--force"), true)] {
        let mut args = vec!["reproduce", "--only", "core", "--out", report.to_str().unwrap()];
        args.extend(extra);
        let (code, _, stderr) = dexplore(&args);
        assert_eq!(code == 0, ok, "{args:?}: {stderr}");
    }
    // A staging folder of a process that is gone (killed by SIGKILL) is swept at the next start.
    let stale = root.join(".fresh.partial-4194305");
    std::fs::create_dir_all(&stale).unwrap();
    assert_eq!(rrokm_into(&root.join("fresh"), &[]).0, 0);
    assert!(!stale.exists() && partials(&root.join("fresh")).is_empty());
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn sigterm_and_sigint_leave_no_half_written_folder() {
    for signal in ["-TERM", "-INT"] {
        let root = temp_out(&format!("signal{signal}"));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        let out = root.join("map");
        // A map that takes several seconds on the CPU.
        let mut child = Command::new(env!("CARGO_BIN_EXE_dexplore"))
            .args(["map", "--robot", "rediestro", "--samples", "20000000", "--backend", "cpu", "--out"])
            .arg(&out)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let clock = std::time::Instant::now();
        while partials(&out).is_empty() && clock.elapsed().as_secs() < 30 {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        assert!(!partials(&out).is_empty(), "no staging folder appeared");
        std::thread::sleep(std::time::Duration::from_millis(300));
        // The shell's own `kill` (no procps needed).
        let killed = Command::new("sh").args(["-c", &format!("kill {signal} {}", child.id())]).status().unwrap();
        assert!(killed.success());
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(130), "{signal}: {status:?}");
        assert!(partials(&out).is_empty() && !out.exists(), "{signal}: left {:?}", names(&root));
        std::fs::remove_dir_all(&root).ok();
    }
}

/// Bad numbers in scenario files and on the command line (issue 11): each a one-line error that
/// names the field and the value, exit 1, nothing written; none panics, hangs or allocates
/// without bound.
#[test]
fn bad_numbers_are_refused_where_they_are_read() {
    let out = temp_out("badnumbers");
    let planar = |method: &str, path: &str, extra: &str| {
        format!("name = \"b\"\nrobot = \"planar3\"\nsamples = 11\n{method}[path]\n{path}\n{extra}")
    };
    let line = "kind = \"line\"\nfrom = [1.0, 0.0]\nto = [1.5, 0.5]";
    let local = |table: &str| planar("method = \"local\"\n", line, &format!("[local]\n{table}\n"));
    let spatial = |path: &str| {
        format!(
            "name = \"b\"\nrobot = \"rediestro\"\nsamples = 11\n[initial]\nhome = true\n[path]\nkind = \"line\"\nto = [0.3, 0.1, 0.3]\n{path}\n"
        )
    };
    let cases: Vec<(String, &str)> = vec![
        (local("method = \"wpinv\"\nweights = [1.0, 2.0]"), "[local] weights: 2 values for 3 joints"),
        (local("method = \"wpinv\"\nweights = [1.0, -2.0, 1.0]"), "every weight must be positive"),
        (local("method = \"kelmar\"\nzeta = nan"), "[local] zeta: NaN"),
        (local("substeps = 0"), "[local] substeps: 0"),
        (local("substeps = 100000000000"), "[local] substeps: 100000000000"),
        (local("feedback = -1000"), "[local] feedback: -1000"),
        (local("method = \"gp\"\ngain = 1e300"), "[local] gain: 1e300"),
        (planar("", "kind = \"line\"\nfrom = [1.0, 0.0]\nto = [nan, 0.5]", ""), "path.to: entry 1 is NaN"),
        (
            planar("", "kind = \"line\"\nfrom = [1.0, 0.0]\nto = [1.5, 0.5, 0.3]", ""),
            "a planar task takes 2 coordinates",
        ),
        (
            planar("", "kind = \"circle\"\ncenter = [1.0, 0.0]\nradius = 0.2\nrate_deg_per_s = nan", ""),
            "path.rate_deg_per_s: NaN",
        ),
        (planar("", "kind = \"circle\"\ncenter = [1.0, 0.0]\nradius = nan", ""), "path.radius: NaN"),
        (planar("", "kind = \"circle\"\ncenter = [1.0, 0.0]\nradius = -0.2", ""), "path.radius must be positive"),
        (
            planar("", line, "").replace("samples = 11", "samples = 10000000000000"),
            "a sample count of 10000000000000: need 2 to 1000000",
        ),
        (spatial("orientation_rpy_deg = [nan, 0.0, 0.0]"), "path.orientation_rpy_deg: entry 1 is NaN"),
        (spatial("turn_axis = [0.0, 0.0, 0.0]\nturn_deg = 10"), "path.turn_axis is the zero vector"),
        (spatial("turn_axis = [0.0, 0.0, 1.0]\nturn_deg = nan"), "path.turn_deg: NaN"),
    ];
    let file = std::env::temp_dir().join(format!("dexplore-bad-numbers-{}.toml", std::process::id()));
    for (text, needle) in &cases {
        std::fs::write(&file, text).unwrap();
        let command = if text.contains("[local]") { "local" } else { "rrokm" };
        fails_with(
            &[command, "--scenario", file.to_str().unwrap(), "--backend", "cpu", "--out", out.to_str().unwrap()],
            needle,
        );
    }
    std::fs::remove_file(&file).ok();
    let o = out.to_str().unwrap();
    fails_with(
        &["rrokm", "--scenario", "planar-rrokm-line-b", "--samples", "1000000000000", "--out", o],
        "need 2 to 1000000",
    );
    // The memory the request would need: 10¹² samples × 3 joints × 0.1 kB.
    fails_with(
        &["rrokm", "--scenario", "planar-rrokm-line-b", "--samples", "1000000000000", "--out", o],
        &format!("the motion would need about {:.1} GiB of memory", 1e12 * 300.0 / 1073741824.0),
    );
    fails_with(&["map", "--robot", "rediestro", "--samples", "18446744073709551615", "--out", o], "at most 1e10");
    fails_with(
        &["map", "--robot", "planar3", "--phi-samples", "1000000000", "--out", o],
        "at most 100000 orientations",
    );
    fails_with(
        &["sweep", "--scenario", "planar-rrodm", "--grid", "q=0.1:10:1000;r=0.1:10:1000;s=0.1:10:1000", "--out", o],
        "1.000e9 points; a grid has at most 1000000",
    );
    fails_with(
        &["sweep", "--scenario", "planar-rrodm", "--grid", "q=0.1:10:1000;r=0.1:10:1000;s=0.1:10:1000", "--out", o],
        &format!("points.csv alone would take about {:.1} GiB", 1e9 * 300.0 / 1073741824.0),
    );
    fails_with(
        &["measures", "--robot", "planar3", "--q-rad", "0.1,0.2,0.3", "--qdot-rad", "1e155,0,0"],
        "--qdot-rad: 1e155",
    );
    // Robot files: a device, a folder, overflowing parameters (SI units).
    fails_with(&["measures", "--robot", "/dev/zero", "--q-rad", "0"], "/dev/zero is not a regular file");
    let dh = std::env::temp_dir().join(format!("dexplore-big-{}.toml", std::process::id()));
    for (joints, needle) in [
        ("[[joint]]\na = 1e300\nmass = 1.0\n[[joint]]\na = 1.0\nmass = 1.0\n", "reaches 1e300 m"),
        ("[[joint]]\na = 1.0\nmass = 1e300\n[[joint]]\na = 1.0\nmass = 1.0\n", "has mass 1e300 kg"),
    ] {
        std::fs::write(&dh, format!("name = \"big\"\nconvention = \"standard\"\ntask = \"planar\"\n{joints}")).unwrap();
        fails_with(&["measures", "--robot", dh.to_str().unwrap(), "--q-rad", "0,0"], needle);
    }
    std::fs::remove_file(&dh).ok();
    assert!(!out.exists(), "nothing written");
}

/// The URDF loader is as strict as the TOML one: negative masses, reversed limits and mimic
/// joints are refused, not silently changed.
#[test]
fn urdf_features_that_would_be_silently_wrong_are_refused() {
    let base = std::fs::read_to_string(data("planar3.urdf")).unwrap();
    let file = std::env::temp_dir().join(format!("dexplore-bad-{}.urdf", std::process::id()));
    let first_mass = base.find("<mass value=\"").map(|i| i + "<mass value=\"".len()).unwrap();
    let negative = format!("{}-{}", &base[..first_mass], &base[first_mass..]);
    let first_joint_end = base.find("</joint>").unwrap();
    let mimic = format!("{}<mimic joint=\"other\"/>{}", &base[..first_joint_end], &base[first_joint_end..]);
    let reversed = format!(
        "{}<limit lower=\"1\" upper=\"-1\" effort=\"1\" velocity=\"1\"/>{}",
        &base[..first_joint_end],
        &base[first_joint_end..]
    )
    .replacen("type=\"continuous\"", "type=\"revolute\"", 1);
    for (text, needle) in [
        (negative, "a mass is finite and ≥ 0"),
        (mimic, "mimics joint `other`"),
        (reversed, "reversed or empty limits (lower 1 ≥ upper -1)"),
    ] {
        std::fs::write(&file, text).unwrap();
        fails_with(&["measures", "--robot", file.to_str().unwrap(), "--q-rad", "0,0,0"], needle);
    }
    std::fs::remove_file(&file).ok();
}

/// `path` read into `T`, which writes the same JSON again (NaN and ±∞ are `null` both ways).
fn reads_back<T: serde::de::DeserializeOwned + serde::Serialize>(path: &std::path::Path) -> T {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let typed: T = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let file: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(serde_json::to_value(&typed).unwrap(), file, "{}", path.display());
    typed
}

/// The stdout of a command that must succeed.
fn succeeds(args: &[&str]) -> String {
    let (code, stdout, stderr) = dexplore(args);
    assert_eq!(code, 0, "{args:?}: {stderr}");
    stdout
}

#[test]
fn every_summary_reads_back_into_its_type() {
    use dexplore::commands::{MapDetails, MapSummary, MeasuresReport, MotionSummary};
    let path = |d: &std::path::Path| d.to_str().unwrap().to_string();
    // RROKM, and a local method (whose SQP figures are NaN, written null).
    let out = temp_out("readback-rrokm");
    let (code, _, stderr) = rrokm_into(&out, &[]);
    assert_eq!(code, 0, "{stderr}");
    let m: MotionSummary = reads_back(&out.join("summary.json"));
    assert_eq!((m.method.as_str(), m.samples), ("rrokm", 21));
    let local = temp_out("readback-local");
    let (scenario, backend) = (["--scenario", "planar-rrokm-line-b"], ["--backend", "cpu"]);
    succeeds(
        &[&["local"][..], &scenario, &["--method", "pinv", "--samples", "21"], &backend, &["--out", &path(&local)]]
            .concat(),
    );
    let l: MotionSummary = reads_back(&local.join("summary.json"));
    assert!(l.iterations_mean.is_nan() && l.samples == 21);
    // A planar map and a polished voxel map.
    let planar = temp_out("readback-planar-map");
    succeeds(&[&["map", "--robot", "planar3", "--cell", "0.05"][..], &backend, &["--out", &path(&planar)]].concat());
    let p: MapSummary = reads_back(&planar.join("summary.json"));
    assert!(matches!(p.details, MapDetails::Planar { .. }) && p.cells > 0);
    let voxel = temp_out("readback-voxel-map");
    let polished = ["map", "--robot", "rediestro", "--samples", "3000", "--polish"];
    succeeds(&[&polished[..], &backend, &["--out", &path(&voxel)]].concat());
    let v: MapSummary = reads_back(&voxel.join("summary.json"));
    assert!(matches!(v.details, MapDetails::Voxel { polish: Some(_), .. }) && v.configurations == 3000);
    // The measures' JSON on stdout.
    let stdout = succeeds(&["measures", "--robot", "rediestro", "--q-deg", "0,0,0,0,0,0,0"]);
    let file = std::env::temp_dir().join(format!("dexplore-readback-measures-{}.json", std::process::id()));
    std::fs::write(&file, &stdout).unwrap();
    let r: MeasuresReport = reads_back(&file);
    assert_eq!(r.q.len(), 7);
    for d in [&out, &local, &planar, &voxel] {
        std::fs::remove_dir_all(d).ok();
    }
    std::fs::remove_file(&file).ok();
}
