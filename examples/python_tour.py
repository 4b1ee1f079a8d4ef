#!/usr/bin/env python3
"""A first tour of dexplore from Python: load a URDF, map where the arm is dexterous, follow a
line with RROKM, and plot both (matplotlib) into PNGs.

    pip install .            # from the repository root (builds the extension with maturin)
    pip install matplotlib
    python examples/python_tour.py [--out examples/out]
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import dexplore  # noqa: E402

HERE = Path(__file__).resolve().parent


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=HERE / "out")
    ap.add_argument("--samples", type=int, default=400_000)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    # 1. A robot from its URDF, and every measure at its home pose.
    robot = dexplore.Robot.from_urdf(HERE.parent / "tests/data/panda/panda.urdf", tip="panda_link8", task="pose")
    home = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    m = robot.measures(home)
    print(f"{robot}: at home M3 = {m['m3']:.3f}, cond(J) = {m['m2']:.2f}, cond(M) = {m['cond_m']:.1f}")

    # 2. A voxel dexterity map, and its slice through the home pose's height.
    dmap = dexplore.map(robot, cell=0.05, samples=args.samples)
    z = m["position"][2]
    layer = np.abs(dmap.centres[:, 2] - z) < dmap.cell / 2
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    sc = ax.scatter(dmap.centres[layer, 0], dmap.centres[layer, 1], c=dmap.best[layer], marker="s", s=28, cmap="viridis")
    ax.plot(*m["position"][:2], "r*", ms=12, label="home")
    ax.set(xlabel="x (m)", ylabel="y (m)", title=f"Panda: best M3 per voxel, slice z = {z:.2f} m", aspect="equal")
    ax.legend(loc="lower left")
    fig.colorbar(sc, label="best M3 (1 = isotropic)")
    fig.tight_layout()
    fig.savefig(args.out / "panda_map_slice.png", dpi=120)
    print(f"map: {len(dmap.best)} voxels from {dmap.samples} configurations ({dmap.backend})")

    # 3. RROKM along a line: M3 maximized at every sample, the tip on the path.
    motion = dexplore.rrokm(dexplore.Scenario.from_file(HERE / "panda_line_rrokm.toml"))
    fig, (a, b) = plt.subplots(2, 1, figsize=(6, 5.5), sharex=True)
    a.plot(motion.t, motion.q, lw=1.5)
    a.set(ylabel="q (rad)", title=f"Panda, RROKM on a 0.3 m line ({motion.seconds * 1e3:.0f} ms)")
    a.legend([f"q{i + 1}" for i in range(robot.dof)], ncol=4, fontsize=8)
    b.plot(motion.t, motion.m3, "k", lw=1.5)
    b.set(xlabel="t (s)", ylabel="M3")
    fig.tight_layout()
    fig.savefig(args.out / "panda_rrokm_line.png", dpi=120)
    print(f"rrokm: {len(motion.t)} samples, M3 from {motion.m3.min():.3f} to {motion.m3.max():.3f}, max tracking error {motion.error.max():.1e} m")
    print(f"plots in {args.out}")


if __name__ == "__main__":
    main()
