#!/usr/bin/env python3
"""The full measure set of a batch of REDIESTRO configurations through Python
(`Robot.measures`: numpy in, numpy out), through the Rust API (`measures_batch`, timed inside
Rust on the same batch) and, per configuration, with Pinocchio (forward kinematics, frame
Jacobian, CRBA and gravity alone, none of the measures), all on one thread.

Usage: python benches/python_measures.py [--configs N] [--out benches/python_measures.json]
Writes the JSON that `dexplore reproduce` renders in results/REPORT.md.
"""

import argparse
import datetime
import json
import os
import platform
import statistics
import time

os.environ["RAYON_NUM_THREADS"] = "1"  # before the extension starts its thread pool

import numpy as np  # noqa: E402

import dexplore  # noqa: E402
from dexplore import _dexplore  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--configs", type=int, default=100_000)
    ap.add_argument("--pinocchio-configs", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "python_measures.json"))
    args = ap.parse_args()
    robot = dexplore.Robot.builtin("rediestro")
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    q = np.random.default_rng(1).uniform(lo, hi, size=(args.configs, robot.dof))

    # Interleaved, so that a change in the machine's speed during the run hits both alike.
    python, rust = [], []
    for _ in range(args.repeats):
        t = time.perf_counter()
        m = robot.measures(q)
        python.append(time.perf_counter() - t)
        rust += _dexplore._time_measures_batch(robot, q, 1)
    assert m["mass_matrix"].shape == (args.configs, 7, 7)

    row = {
        "date": datetime.date.today().isoformat(),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
        "robot": "rediestro",
        "configurations": args.configs,
        "threads": 1,
        "python_seconds": statistics.median(python),
        "rust_seconds": statistics.median(rust),
    }
    row["python_over_rust"] = row["python_seconds"] / row["rust_seconds"]
    try:
        import pinocchio as pin

        model = pin.buildModelFromXML(robot.to_urdf())
        data = model.createData()
        frame = model.getFrameId("tool")
        # Pinocchio's q: a continuous joint (no limits in the URDF) is (cos θ, sin θ).
        nq = [j.nq for j in model.joints[1:]]
        qp = [
            np.concatenate([[np.cos(a), np.sin(a)] if k == 2 else [a] for a, k in zip(x, nq)])
            for x in q[: args.pinocchio_configs]
        ]
        t = time.perf_counter()
        for x in qp:
            pin.forwardKinematics(model, data, x)
            pin.updateFramePlacements(model, data)
            pin.computeFrameJacobian(model, data, x, frame, pin.LOCAL_WORLD_ALIGNED)
            pin.crba(model, data, x)
            pin.computeGeneralizedGravity(model, data, x)
        row["pinocchio_configurations"] = len(qp)
        row["pinocchio_us_per_config"] = (time.perf_counter() - t) / len(qp) * 1e6
        row["pinocchio_version"] = pin.__version__
    except ImportError:
        row["pinocchio_us_per_config"] = None
    row["python_us_per_config"] = row["python_seconds"] / args.configs * 1e6
    with open(args.out, "w") as f:
        json.dump(row, f, indent=2)
        f.write("\n")
    print(json.dumps(row, indent=2))


if __name__ == "__main__":
    main()
