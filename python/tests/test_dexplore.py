"""Tests of the Python package: the measures against Pinocchio (an independent implementation,
computed here), the solvers against the command line's own files, shapes, dtypes and errors.

Run by tools/test (the README's test command), which builds the package into a virtual
environment first. The command line binary is taken from DEXPLORE_BIN, else target/release.
"""

import json
import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import dexplore

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"
BIN = Path(os.environ.get("DEXPLORE_BIN", ROOT / "target" / "release" / "dexplore"))


def cli(*args):
    """Runs the command line; its stdout."""
    if not BIN.exists():
        pytest.fail(f"{BIN}: build the binary first (cargo build --release) or set DEXPLORE_BIN")
    done = subprocess.run([str(BIN), *args], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout


def random_configurations(robot, count, seed):
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    return np.random.default_rng(seed).uniform(lo, hi, size=(count, robot.dof))


def pinocchio_model(urdf_text, gravity):
    model = pin.buildModelFromXML(urdf_text)
    model.gravity.linear = np.asarray(gravity)
    return model


def to_pinocchio(model, q):
    """Plain joint values to Pinocchio's q: a continuous joint is (cos θ, sin θ)."""
    out = []
    for joint, x in zip(model.joints[1:], q):
        out.extend([np.cos(x), np.sin(x)] if joint.nq == 2 else [x])
    return np.array(out)


@pytest.mark.parametrize(
    "name,load,tip",
    [
        # REDIESTRO is built from the thesis's DH table; Pinocchio reads the URDF dexplore writes.
        ("rediestro", lambda: dexplore.Robot.builtin("rediestro"), "tool"),
        ("planar3.urdf", lambda: dexplore.Robot.from_urdf(DATA / "planar3.urdf"), "tip"),
        ("random_arm.urdf", lambda: dexplore.Robot.from_urdf(DATA / "random_arm.urdf", tip="tool"), "tool"),
    ],
)
def test_measures_match_pinocchio(name, load, tip):
    robot = load()
    urdf = robot.to_urdf() if name == "rediestro" else (DATA / name).read_text()
    model = pinocchio_model(urdf, robot.gravity)
    data = model.createData()
    frame = model.getFrameId(tip)
    qs = random_configurations(robot, 40, seed=len(name))
    m = robot.measures(qs)
    assert m["mass_matrix"].shape == (40, robot.dof, robot.dof)
    for k, q in enumerate(qs):
        qp = to_pinocchio(model, q)
        pin.forwardKinematics(model, data, qp)
        pin.updateFramePlacements(model, data)
        placement = data.oMf[frame]
        jac = pin.computeFrameJacobian(model, data, qp, frame, pin.LOCAL_WORLD_ALIGNED)
        mass = pin.crba(model, data, qp)
        mass = np.triu(mass) + np.triu(mass, 1).T
        gravity = pin.computeGeneralizedGravity(model, data, qp)
        scale = 1.0 + np.abs(mass).max()
        np.testing.assert_allclose(m["position"][k], placement.translation, rtol=0, atol=1e-10)
        np.testing.assert_allclose(m["rotation"][k], placement.rotation, rtol=0, atol=1e-10)
        np.testing.assert_allclose(m["geometric_jacobian"][k], jac, rtol=0, atol=1e-10)
        np.testing.assert_allclose(m["mass_matrix"][k], mass, rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(m["gravity"][k], gravity, rtol=0, atol=1e-10 * (1 + np.abs(gravity).max()))


def test_measures_match_the_command_line():
    robot = dexplore.Robot.builtin("rediestro")
    qs = random_configurations(robot, 3, seed=4)
    m = robot.measures(qs)
    for k, q in enumerate(qs):
        want = json.loads(cli("measures", "--robot", "rediestro", "--q-rad", ",".join(repr(float(x)) for x in q)))
        for key in ["position", "rotation", "jacobian", "singular_values", "mass_matrix", "gravity"]:
            np.testing.assert_allclose(m[key][k], np.array(want[key]), rtol=1e-13, atol=1e-13, err_msg=key)
        for key in ["m1", "m2", "m3", "m4", "cond_m", "dci"]:
            assert m[key][k] == pytest.approx(want[key], rel=1e-13), key


def test_gpu_scalar_measures_agree_with_the_f64_reference():
    robot = dexplore.Robot.builtin("rediestro")
    qs = random_configurations(robot, 500, seed=8)
    ref = robot.measures(qs)
    gpu = robot.measures(qs, backend="gpu", precision="f32", matrices=False)
    assert gpu.backend.startswith("gpu"), gpu.backend
    assert "mass_matrix" not in gpu
    # f32 on the adapter: the same tolerance as the Rust batch tests (1e-5 × cond).
    np.testing.assert_allclose(gpu["position"], ref["position"], atol=1e-5)
    for key in ["m3", "m4"]:
        assert np.all(np.abs(gpu[key] - ref[key]) <= 1e-5 * (1 + ref["m2"])), key
    assert np.all(np.abs(gpu["cond_m"] - ref["cond_m"]) <= 1e-5 * ref["cond_m"] ** 2)
    with pytest.raises(ValueError, match="CPU only"):
        robot.measures(qs, backend="gpu", matrices=True)


def test_shapes_and_dtypes():
    robot = dexplore.Robot.builtin("planar3")
    one = robot.measures([0.1, 0.2, 0.3])
    assert one["position"].shape == (3,) and one["m3"].shape == ()
    assert one["jacobian"].shape == (2, 3) and one["singular_values"].shape == (2,)
    many = robot.measures(np.zeros((5, 3), dtype=np.int32))
    assert many["jacobian"].shape == (5, 2, 3) and many["m1"].dtype == np.float64
    assert sorted(many.keys()) == sorted(dict(many.items()).keys())
    np.testing.assert_array_equal(many.m1, many["m1"])
    for bad, match in [
        (np.zeros((2, 4)), "shape"),
        (np.zeros(2), "shape"),
        (np.zeros((2, 2, 3)), "shape"),
        (np.array([1 + 1j, 0, 0]), "dtype"),
        (np.array([True, False, True]), "dtype"),
        (["a", "b", "c"], "dtype"),
        ([0.0, np.nan, 0.0], "NaN"),
        ([0.0, np.inf, 0.0], "inf"),
    ]:
        with pytest.raises(ValueError, match=match):
            robot.measures(bad)
    # A number out of range travels with the error.
    with pytest.raises(ValueError) as e:
        robot.measures([0.0, np.inf, 0.0])
    assert e.value.value == np.inf
    with pytest.raises(ValueError, match="not one of auto, gpu, cpu"):
        robot.measures([0, 0, 0], backend="tpu")


def test_gil_is_released_while_measures_run():
    robot = dexplore.Robot.builtin("rediestro")
    qs = random_configurations(robot, 200_000, seed=1)
    ticks = [0]
    running = [True]

    def count():
        while running[0]:
            ticks[0] += 1

    t = threading.Thread(target=count)
    t.start()
    time.sleep(0.05)
    before = ticks[0]
    robot.measures(qs)
    during = ticks[0] - before
    running[0] = False
    t.join()
    # With the GIL held for the whole call the other thread could not count at all.
    assert during > 10_000, during


def test_bad_robots_and_scenarios_raise_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown built-in robot"):
        dexplore.Robot.builtin("nope")
    with pytest.raises(OSError):
        dexplore.Robot.from_urdf(tmp_path / "missing.urdf")
    with pytest.raises(ValueError, match="joint"):
        dexplore.Robot.from_urdf(DATA / "bad_joint_type.urdf")
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot name='x'><link name='a'/>")
    with pytest.raises(ValueError):
        dexplore.Robot.from_urdf(bad)
    with pytest.raises(ValueError, match=r"\.toml"):
        dexplore.Robot.from_dh(DATA / "planar3.urdf")
    with pytest.raises(ValueError):
        dexplore.Scenario.from_file(DATA / "bad_unknown_key.toml")
    with pytest.raises(ValueError, match="unknown built-in scenario"):
        dexplore.Scenario.builtin("nope")
    with pytest.raises(ValueError, match="out of reach"):
        dexplore.rrokm(dexplore.Scenario.from_file(DATA / "out_of_reach.toml"))


def test_solver_error_carries_the_residual():
    s = dexplore.Scenario.from_file(DATA / "rrodm_unsolvable.toml")
    with pytest.raises(dexplore.SolverError, match="did not converge") as e:
        dexplore.rrodm(s)
    assert isinstance(e.value, RuntimeError)
    assert e.value.residual > e.value.tolerance > 0
    assert e.value.iterations == 2
    # Every attempt of the default solve failed (each at Newton's limit of 2 iterations).
    assert (e.value.solver, e.value.reason) == ("RRODM (every guess)", "NoCandidate")


def read_csv(path):
    lines = Path(path).read_text().splitlines()
    head = lines[0].split(",")
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    return {h: rows[:, i] for i, h in enumerate(head)}


def columns(table, prefix, n):
    return np.column_stack([table[f"{prefix}_{i + 1}"] for i in range(n)])


@pytest.mark.parametrize("name", ["planar-rrokm-line-a", "rediestro-rrokm-line"])
def test_rrokm_matches_the_command_line(name, tmp_path):
    cli("rrokm", "--scenario", name, "--backend", "cpu", "--out", str(tmp_path / "o"))
    want = read_csv(tmp_path / "o" / "trajectory.csv")
    s = dexplore.Scenario.builtin(name)
    got = dexplore.rrokm(s)
    n = s.robot.dof
    np.testing.assert_allclose(got.t, want["t"], atol=1e-12)
    np.testing.assert_allclose(got.q, columns(want, "q", n), atol=1e-9)
    np.testing.assert_allclose(got.m3, want["m3"], atol=1e-9)
    assert got.q.shape == (len(s.times), n)
    df = got.to_pandas()
    assert list(df.columns[:2]) == ["t", "q_1"] and len(df) == len(s.times)


def test_local_matches_the_command_line(tmp_path):
    cli("local", "--scenario", "planar-rrokm-line-a", "--method", "pinv", "--backend", "cpu", "--out", str(tmp_path / "o"))
    want = read_csv(tmp_path / "o" / "trajectory.csv")
    got = dexplore.local(dexplore.Scenario.builtin("planar-rrokm-line-a"), method="pinv")
    np.testing.assert_allclose(got.q, columns(want, "q", 3), atol=1e-9)


@pytest.mark.parametrize("q_scale", [None, 0.0])
def test_rrodm_matches_the_command_line(q_scale, tmp_path):
    args = ["rrodm", "--scenario", "planar-rrodm", "--backend", "cpu", "--out", str(tmp_path / "o")]
    if q_scale is not None:
        args += ["--q-scale", str(q_scale)]
    cli(*args)
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    want = read_csv(tmp_path / "o" / "trajectory.csv")
    got = dexplore.rrodm(dexplore.Scenario.builtin("planar-rrodm"), q_scale=q_scale)
    assert got.objective == pytest.approx(summary["metrics"]["objective"], rel=1e-9)
    assert got.certified and got.certificate == summary["certificate"]
    assert got.iterations == summary["iterations_total"]
    np.testing.assert_allclose(got.t, want["t"], atol=1e-12)
    np.testing.assert_allclose(got.q, columns(want, "q", 3), atol=1e-8)
    np.testing.assert_allclose(got.tau, columns(want, "tau", 3), atol=1e-6)
    assert got.metrics["objective"] == pytest.approx(got.objective)
    assert got.to_pandas().shape[0] == len(got.t)


def test_map_voxels_hold_their_best_configurations():
    robot = dexplore.Robot.builtin("rediestro")
    m = dexplore.map(robot, cell=0.1, samples=20_000, backend="cpu")
    k = len(m.best)
    assert m.centres.shape == (k, 3) and m.best_m3_q.shape == (k, robot.dof) and k > 10
    assert m.counts.sum() == m.samples == 20_000
    np.testing.assert_array_equal(m.best, m.values["m3"])
    # Each voxel's best-M3 configuration, evaluated by the batch measures, lies in its voxel and
    # has the voxel's best M3.
    again = robot.measures(m.best_m3_q)
    assert np.all(np.abs(again["position"] - m.centres) <= m.cell / 2 + 1e-12)
    np.testing.assert_allclose(again["m3"], m.best, rtol=1e-12)
    assert np.all((m.best > 0) & (m.best <= 1))


def test_sweep_writes_the_points_it_returns(tmp_path):
    out = tmp_path / "sweep"
    s = dexplore.sweep(dexplore.Scenario.builtin("planar-rrodm"), grid="q=0.5:1:2", out=out)
    assert s.summary["points"] == 2 and s.summary["converged"] == 2
    assert (out / "points.csv").exists() and (out / "summary.json").exists()
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["front"] == s.summary["front"]
    assert sorted(s.points["w_q"]) == [0.5, 1.0]
    assert list(s.points["certificate"]) == ["local minimum"] * 2
    assert s.to_pandas().shape[0] == 2


def test_type_stubs_name_the_whole_native_module():
    import ast

    import dexplore._dexplore as native

    tree = ast.parse((Path(dexplore.__file__).parent / "_dexplore.pyi").read_text())
    stubbed = {n.name: n for n in tree.body if isinstance(n, (ast.ClassDef, ast.FunctionDef))}
    public = {k for k in dir(native) if not k.startswith("_")}
    assert set(stubbed) == public
    for name, node in stubbed.items():
        if isinstance(node, ast.ClassDef):
            cls = getattr(native, name)
            # Measures' arrays and SolverError's numbers are instance attributes (set per call).
            dynamic = name in ("Measures", "SolverError")
            for member in node.body:
                member_name = getattr(member, "name", None)
                if member_name is None and not dynamic and isinstance(member, ast.AnnAssign):
                    member_name = member.target.id
                if member_name and not member_name.startswith("__"):
                    assert hasattr(cls, member_name), f"{name}.{member_name}"
