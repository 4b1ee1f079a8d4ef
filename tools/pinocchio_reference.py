#!/usr/bin/env python3
"""Independent Pinocchio reference fixture for the dexplore kinematics/dynamics tests.

What it does
------------
With a fixed random seed (SEED below) this script

1. generates a random 7-DoF serial-chain URDF, ``tests/data/random_arm.urdf``
   (robot name "random_arm"):

   * root link ``base`` (no inertial; the base is fixed so its mass is irrelevant),
   * 7 moving joints ``joint1`` .. ``joint7`` with child links ``link1`` .. ``link7``,
     types (in chain order) given by JOINT_TYPES below: revolute (with ``<limit>``),
     prismatic (with ``<limit>``) and one ``continuous`` joint,
   * every joint has a random ``<origin xyz rpy>`` (xyz in [-0.3, 0.3] m, rpy in
     [-pi, pi]) and a random, non axis-aligned unit ``<axis>``,
   * between joint3 and joint4 an extra ``fixed`` joint ``joint3_fixed`` (random origin)
     whose child link ``link3_fixed`` HAS an inertial, so its mass must be merged into
     ``link3``; joint4's parent is ``link3_fixed``,
   * after joint7 a ``fixed`` joint ``tool_joint`` (random origin) to the massless link
     ``tool``,
   * every moving link (and link3_fixed) has a random ``<inertial>``: mass in [0.5, 5] kg,
     random ``<origin xyz rpy>`` (all rpy components non-zero) and a physically valid
     inertia tensor (principal moments I1 = b+c, I2 = a+c, I3 = a+b with a, b, c > 0,
     which is positive definite and strictly satisfies the triangle inequality, rotated
     by a random rotation).  ``ixx ixy ixz iyy iyz izz`` are the tensor entries about the
     inertial origin, expressed in the inertial frame (URDF convention).
     All random numbers are written with Python ``repr`` (shortest exact round-trip,
     i.e. up to 17 significant digits).

2. loads the URDF with ``pinocchio.buildModelFromUrdf`` (fixed base), gravity
   (0, 0, -9.81), and for 25 random states (q uniform in [-pi, pi] for revolute and
   continuous joints -- revolute limits are slightly wider than [-pi, pi] --, uniform
   within the limits for prismatic joints; qd, qdd standard normal) computes

   * the world pose of frame "tool" (position, rotation matrix as rows),
   * the frame Jacobian of "tool" in LOCAL_WORLD_ALIGNED (6x7, linear rows first),
   * the mass matrix (crba, symmetrised),
   * rnea(q, qd, qdd), the generalized gravity, nonLinearEffects (C qd + g),
   * computeRNEADerivatives -> dtau/dq, dtau/dqd (7x7 each, w.r.t. the plain
     generalized coordinates / velocities),

   and writes them to ``tests/data/random_arm_pinocchio.json``.

Continuous joints
-----------------
Pinocchio represents a URDF ``continuous`` joint as a RevoluteUnbounded(Unaligned) joint
with nq = 2 (q = [cos(theta), sin(theta)]) and nv = 1.  The generated arm keeps ONE
continuous joint (joint3), so the Pinocchio model has nq = 8 and nv = 7.  The fixture
always stores *plain* generalized coordinates (7 numbers: the angle theta for the
continuous joint); the script converts with ``plain_to_pin`` (theta -> cos, sin) before
calling Pinocchio.  Velocities, accelerations and all derivatives live in the tangent
space (nv = 7), which coincides with d/dtheta, so no conversion is needed there.
This is asserted (nv == 7, nq == 7 + number of continuous joints, per-joint nq).

Self-checks (printed, not written to the fixture)
-------------------------------------------------
* Jacobian (linear and angular rows) vs central finite differences of the tool pose
  w.r.t. the plain coordinates,
* M vs the columns rnea(q, 0, e_i) - rnea(q, 0, 0) with gravity set to zero,
* dtau/dq, dtau/dqd vs central finite differences of rnea,
* an independent pure-numpy forward kinematics + world-frame recursive Newton-Euler
  built directly from the generator's parameters (not from Pinocchio's URDF parser),
  compared against Pinocchio on all 25 samples (tool pose, Jacobian, M, tau, g).
The script exits with a non-zero status if any check exceeds TOL.

How to rerun
------------
From the crate root::

    python3 tools/pinocchio_reference.py

Requires Python 3 with numpy, scipy and Pinocchio >= 3 (``pip install pin``).
The output is deterministic for a given SEED (and numpy version).
"""

import json
import os
import sys

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

SEED = 20240607
N_SAMPLES = 25
GRAVITY = np.array([0.0, 0.0, -9.81])
TOL = 1e-6

# Moving joint types in chain order (base -> tool).  At least 2 prismatic, one continuous.
JOINT_TYPES = ["revolute", "prismatic", "continuous", "revolute", "prismatic", "revolute", "revolute"]
FIXED_AFTER = 3  # extra fixed joint inserted between joint3 and joint4 (1-based)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA_DIR = os.path.join(ROOT, "tests", "data")
URDF_PATH = os.path.join(DATA_DIR, "random_arm.urdf")
JSON_PATH = os.path.join(DATA_DIR, "random_arm_pinocchio.json")


# ----------------------------------------------------------------------------------------
# random model generation
# ----------------------------------------------------------------------------------------
def rpy_to_matrix(rpy):
    """URDF convention: R = Rz(yaw) * Ry(pitch) * Rx(roll) (fixed-axis XYZ)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def random_origin(rng):
    xyz = rng.uniform(-0.3, 0.3, 3)
    rpy = rng.uniform(-np.pi, np.pi, 3)
    return xyz, rpy


def random_axis(rng):
    while True:
        a = rng.normal(size=3)
        a /= np.linalg.norm(a)
        if np.min(np.abs(a)) > 0.1:  # clearly not axis-aligned
            return a


def random_inertial(rng):
    mass = rng.uniform(0.5, 5.0)
    xyz = rng.uniform(-0.3, 0.3, 3)
    while True:
        rpy = rng.uniform(-np.pi, np.pi, 3)
        if np.min(np.abs(rpy)) > 0.1:
            break
    # second moments a, b, c > 0 -> principal moments b+c, a+c, a+b (triangle inequality holds strictly)
    a, b, c = mass * rng.uniform(0.002, 0.05, 3)
    principal = np.array([b + c, a + c, a + b])
    rot = Rotation.random(random_state=rng).as_matrix()
    inertia = rot @ np.diag(principal) @ rot.T
    inertia = 0.5 * (inertia + inertia.T)
    ev = np.linalg.eigvalsh(inertia)
    assert ev.min() > 0 and ev[0] + ev[1] > ev[2], "invalid inertia"
    return {"mass": mass, "xyz": xyz, "rpy": rpy, "inertia": inertia}


def generate(rng):
    """Return a list of chain elements, base -> tool.  Each element is a dict describing
    one joint and its child link."""
    chain = []
    parent = "base"
    for i, jtype in enumerate(JOINT_TYPES, start=1):
        xyz, rpy = random_origin(rng)
        el = {
            "name": f"joint{i}",
            "type": jtype,
            "parent": parent,
            "child": f"link{i}",
            "xyz": xyz,
            "rpy": rpy,
            "axis": random_axis(rng),
            "inertial": random_inertial(rng),
        }
        if jtype == "revolute":
            # wider than [-pi, pi] so that the sampled angles are always within limits
            el["lower"] = -np.pi - rng.uniform(0.01, 0.5)
            el["upper"] = np.pi + rng.uniform(0.01, 0.5)
        elif jtype == "prismatic":
            el["lower"] = -rng.uniform(0.1, 0.4)
            el["upper"] = rng.uniform(0.1, 0.4)
        chain.append(el)
        parent = el["child"]
        if i == FIXED_AFTER:
            fxyz, frpy = random_origin(rng)
            chain.append({
                "name": f"joint{i}_fixed",
                "type": "fixed",
                "parent": parent,
                "child": f"link{i}_fixed",
                "xyz": fxyz,
                "rpy": frpy,
                "inertial": random_inertial(rng),
            })
            parent = f"link{i}_fixed"
    txyz, trpy = random_origin(rng)
    chain.append({
        "name": "tool_joint",
        "type": "fixed",
        "parent": parent,
        "child": "tool",
        "xyz": txyz,
        "rpy": trpy,
        "inertial": None,
    })
    return chain


def f(x):
    return repr(float(x))


def vec(v):
    return " ".join(f(x) for x in v)


def write_urdf(chain, path):
    lines = ['<?xml version="1.0"?>',
             "<!-- Generated by tools/pinocchio_reference.py (seed %d). Do not edit by hand. -->" % SEED,
             '<robot name="random_arm">',
             '  <link name="base"/>']
    for el in chain:
        lines.append(f'  <joint name="{el["name"]}" type="{el["type"]}">')
        lines.append(f'    <parent link="{el["parent"]}"/>')
        lines.append(f'    <child link="{el["child"]}"/>')
        lines.append(f'    <origin xyz="{vec(el["xyz"])}" rpy="{vec(el["rpy"])}"/>')
        if el["type"] != "fixed":
            lines.append(f'    <axis xyz="{vec(el["axis"])}"/>')
        if el["type"] in ("revolute", "prismatic"):
            lines.append(f'    <limit lower="{f(el["lower"])}" upper="{f(el["upper"])}" effort="100" velocity="10"/>')
        lines.append("  </joint>")
        inert = el["inertial"]
        if inert is None:
            lines.append(f'  <link name="{el["child"]}"/>')
        else:
            I = inert["inertia"]
            lines.append(f'  <link name="{el["child"]}">')
            lines.append("    <inertial>")
            lines.append(f'      <origin xyz="{vec(inert["xyz"])}" rpy="{vec(inert["rpy"])}"/>')
            lines.append(f'      <mass value="{f(inert["mass"])}"/>')
            lines.append(f'      <inertia ixx="{f(I[0, 0])}" ixy="{f(I[0, 1])}" ixz="{f(I[0, 2])}" '
                         f'iyy="{f(I[1, 1])}" iyz="{f(I[1, 2])}" izz="{f(I[2, 2])}"/>')
            lines.append("    </inertial>")
            lines.append("  </link>")
    lines.append("</robot>")
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


# ----------------------------------------------------------------------------------------
# Pinocchio helpers
# ----------------------------------------------------------------------------------------
class PinArm:
    def __init__(self, urdf_path, joint_names, joint_types):
        self.model = pin.buildModelFromUrdf(urdf_path)  # fixed base
        self.model.gravity.linear = GRAVITY.copy()
        self.data = self.model.createData()
        m = self.model
        n_cont = joint_types.count("continuous")
        assert m.nv == 7, m.nv
        assert m.nq == 7 + n_cont, m.nq
        # joint 0 is "universe"; the remaining ones must be the moving joints in chain order
        assert list(m.names)[1:] == joint_names, list(m.names)
        self.idx_q, self.nq_j = [], []
        for k, jt in enumerate(joint_types):
            jm = m.joints[k + 1]
            assert jm.idx_v == k and jm.nv == 1, (jm.shortname(), jm.idx_v)
            assert jm.nq == (2 if jt == "continuous" else 1), (jt, jm.shortname())
            self.idx_q.append(jm.idx_q)
            self.nq_j.append(jm.nq)
        self.tool = m.getFrameId("tool")
        assert self.tool < len(m.frames) and m.frames[self.tool].name == "tool"
        self.shortnames = [m.joints[k + 1].shortname() for k in range(7)]

    def plain_to_pin(self, q):
        qp = np.zeros(self.model.nq)
        for k in range(7):
            i = self.idx_q[k]
            if self.nq_j[k] == 2:
                qp[i], qp[i + 1] = np.cos(q[k]), np.sin(q[k])
            else:
                qp[i] = q[k]
        return qp

    def tool_pose(self, q):
        qp = self.plain_to_pin(q)
        pin.framesForwardKinematics(self.model, self.data, qp)
        oMf = self.data.oMf[self.tool]
        return oMf.translation.copy(), oMf.rotation.copy()

    def jacobian(self, q):
        qp = self.plain_to_pin(q)
        return pin.computeFrameJacobian(self.model, self.data, qp, self.tool, pin.LOCAL_WORLD_ALIGNED).copy()

    def mass_matrix(self, q):
        M = pin.crba(self.model, self.data, self.plain_to_pin(q)).copy()
        return np.triu(M) + np.triu(M, 1).T

    def rnea(self, q, qd, qdd, model=None):
        model = model or self.model
        data = model.createData() if model is not self.model else self.data
        return pin.rnea(model, data, self.plain_to_pin(q), qd, qdd).copy()

    def gravity(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, self.plain_to_pin(q)).copy()

    def bias(self, q, qd):
        return pin.nonLinearEffects(self.model, self.data, self.plain_to_pin(q), qd).copy()

    def rnea_derivatives(self, q, qd, qdd):
        dq, dv, _ = pin.computeRNEADerivatives(self.model, self.data, self.plain_to_pin(q), qd, qdd)
        return np.array(dq).copy(), np.array(dv).copy()


# ----------------------------------------------------------------------------------------
# Independent pure-numpy model (from generator parameters, not from the URDF parser)
# ----------------------------------------------------------------------------------------
def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def axis_angle(axis, th):
    k = skew(axis)
    return np.eye(3) + np.sin(th) * k + (1 - np.cos(th)) * k @ k


def crm(v):  # motion cross product, spatial vectors ordered (angular; linear)
    w, u = v[:3], v[3:]
    out = np.zeros((6, 6))
    out[:3, :3] = skew(w)
    out[3:, :3] = skew(u)
    out[3:, 3:] = skew(w)
    return out


def crf(v):
    return -crm(v).T


class NumpyArm:
    """World-frame spatial-vector forward kinematics and RNEA."""

    def __init__(self, chain):
        self.chain = chain

    def _kinematics(self, q):
        """Return tool pose, per-moving-joint world screw axes S (6, about the world origin)
        and per-moving-joint 6x6 world spatial inertia about the world origin (fixed
        children merged)."""
        R, p = np.eye(3), np.zeros(3)
        S, I6 = [], []
        k = 0
        for el in self.chain:
            Ro = rpy_to_matrix(el["rpy"])
            p = p + R @ el["xyz"]
            R = R @ Ro
            if el["type"] != "fixed":
                z = R @ el["axis"]
                if el["type"] == "prismatic":
                    S.append(np.concatenate([np.zeros(3), z]))
                    p = p + z * q[k]
                else:
                    S.append(np.concatenate([z, np.cross(p, z)]))
                    R = R @ axis_angle(el["axis"], q[k])
                I6.append(np.zeros((6, 6)))
                k += 1
            inert = el["inertial"]
            if inert is not None:
                Ri = R @ rpy_to_matrix(inert["rpy"])
                c = p + R @ inert["xyz"]
                Ic = Ri @ inert["inertia"] @ Ri.T
                m = inert["mass"]
                cx = skew(c)
                blk = np.zeros((6, 6))
                blk[:3, :3] = Ic - m * cx @ cx
                blk[:3, 3:] = m * cx
                blk[3:, :3] = -m * cx
                blk[3:, 3:] = m * np.eye(3)
                I6[-1] += blk  # merged into the last moving body (fixed links included)
        return p, R, S, I6

    def tool_pose(self, q):
        p, R, _, _ = self._kinematics(q)
        return p, R

    def jacobian(self, q):
        p, _, S, _ = self._kinematics(q)
        J = np.zeros((6, 7))
        for k, s in enumerate(S):
            w, v0 = s[:3], s[3:]
            J[:3, k] = v0 + np.cross(w, p)  # velocity of the tool point
            J[3:, k] = w
        return J

    def rnea(self, q, qd, qdd, gravity=GRAVITY):
        _, _, S, I6 = self._kinematics(q)
        n = len(S)
        V = np.zeros(6)
        A = np.concatenate([np.zeros(3), -gravity])
        F = []
        for k in range(n):
            V = V + S[k] * qd[k]
            A = A + S[k] * qdd[k] + crm(V) @ S[k] * qd[k]
            F.append(I6[k] @ A + crf(V) @ I6[k] @ V)
        tau = np.zeros(n)
        for k in reversed(range(n)):
            tau[k] = S[k] @ F[k]
            if k > 0:
                F[k - 1] = F[k - 1] + F[k]
        return tau


def rot_log(R):
    return Rotation.from_matrix(R).as_rotvec()


# ----------------------------------------------------------------------------------------
def main():
    rng = np.random.default_rng(SEED)
    os.makedirs(DATA_DIR, exist_ok=True)
    chain = generate(rng)
    write_urdf(chain, URDF_PATH)
    moving = [el for el in chain if el["type"] != "fixed"]
    joint_names = [el["name"] for el in moving]
    joint_types = [el["type"] for el in moving]

    arm = PinArm(URDF_PATH, joint_names, joint_types)
    print("Pinocchio", pin.__version__, ": nq =", arm.model.nq, "nv =", arm.model.nv)
    for name, jt, sn in zip(joint_names, joint_types, arm.shortnames):
        print(f"  {name:8s} {jt:11s} -> {sn}")
    print("  total mass (pinocchio) =", pin.computeTotalMass(arm.model))

    def sample_state():
        q = np.zeros(7)
        for k, el in enumerate(moving):
            if el["type"] == "prismatic":
                q[k] = rng.uniform(el["lower"], el["upper"])
            else:
                q[k] = rng.uniform(-np.pi, np.pi)
        return q, rng.normal(size=7), rng.normal(size=7)

    samples = []
    for _ in range(N_SAMPLES):
        q, qd, qdd = sample_state()
        pos, rot = arm.tool_pose(q)
        J = arm.jacobian(q)
        M = arm.mass_matrix(q)
        tau = arm.rnea(q, qd, qdd)
        g = arm.gravity(q)
        b = arm.bias(q, qd)
        dq, dv = arm.rnea_derivatives(q, qd, qdd)
        samples.append({
            "q": q.tolist(), "qd": qd.tolist(), "qdd": qdd.tolist(),
            "tool_position": pos.tolist(), "tool_rotation": rot.tolist(),
            "jacobian": J.tolist(), "mass_matrix": M.tolist(),
            "tau": tau.tolist(), "gravity_torque": g.tolist(), "bias": b.tolist(),
            "dtau_dq": dq.tolist(), "dtau_dqd": dv.tolist(),
        })

    fixture = {
        "urdf": "random_arm.urdf",
        "tip": "tool",
        "gravity": GRAVITY.tolist(),
        "joint_names": joint_names,
        "joint_types": joint_types,
        "samples": samples,
    }
    with open(JSON_PATH, "w") as fh:
        json.dump(fixture, fh, indent=1)
        fh.write("\n")
    print("wrote", URDF_PATH)
    print("wrote", JSON_PATH, f"({N_SAMPLES} samples)")

    # ------------------------------------------------------------------ self-checks
    errs = {}
    s0 = samples[0]
    q0, qd0, qdd0 = (np.array(s0[k]) for k in ("q", "qd", "qdd"))
    h = 1e-6
    J0 = np.array(s0["jacobian"])
    Jfd = np.zeros((6, 7))
    for i in range(7):
        e = np.zeros(7)
        e[i] = h
        pp, Rp = arm.tool_pose(q0 + e)
        pm, Rm = arm.tool_pose(q0 - e)
        Jfd[:3, i] = (pp - pm) / (2 * h)
        Jfd[3:, i] = rot_log(Rp @ Rm.T) / (2 * h)  # world-frame angular velocity
    errs["jacobian linear rows vs FD"] = np.abs(J0[:3] - Jfd[:3]).max()
    errs["jacobian angular rows vs FD"] = np.abs(J0[3:] - Jfd[3:]).max()

    m0 = arm.model.copy()
    m0.gravity.linear = np.zeros(3)
    z = np.zeros(7)
    base = arm.rnea(q0, z, z, model=m0)
    Mcols = np.column_stack([arm.rnea(q0, z, np.eye(7)[i], model=m0) - base for i in range(7)])
    errs["M vs rnea(q,0,e_i)-rnea(q,0,0), g=0"] = np.abs(np.array(s0["mass_matrix"]) - Mcols).max()
    errs["M symmetric/pos.def (min eig > 0)"] = 0.0 if np.linalg.eigvalsh(np.array(s0["mass_matrix"])).min() > 0 else np.inf

    dq_fd = np.zeros((7, 7))
    dv_fd = np.zeros((7, 7))
    for i in range(7):
        e = np.zeros(7)
        e[i] = h
        dq_fd[:, i] = (arm.rnea(q0 + e, qd0, qdd0) - arm.rnea(q0 - e, qd0, qdd0)) / (2 * h)
        dv_fd[:, i] = (arm.rnea(q0, qd0 + e, qdd0) - arm.rnea(q0, qd0 - e, qdd0)) / (2 * h)
    errs["dtau_dq vs FD"] = np.abs(np.array(s0["dtau_dq"]) - dq_fd).max()
    errs["dtau_dqd vs FD"] = np.abs(np.array(s0["dtau_dqd"]) - dv_fd).max()

    # tau = M qdd + bias, bias(qd=0) = g
    e_split = 0.0
    for s in samples:
        e_split = max(e_split, np.abs(np.array(s["tau"]) - np.array(s["mass_matrix"]) @ np.array(s["qdd"])
                                      - np.array(s["bias"])).max())
    errs["tau - (M qdd + bias), all samples"] = e_split

    # independent numpy implementation on all samples
    ref = NumpyArm(chain)
    ep = er = ej = em = et = eg = 0.0
    for s in samples:
        q, qd, qdd = (np.array(s[k]) for k in ("q", "qd", "qdd"))
        p, R = ref.tool_pose(q)
        ep = max(ep, np.abs(p - s["tool_position"]).max())
        er = max(er, np.abs(R - np.array(s["tool_rotation"])).max())
        ej = max(ej, np.abs(ref.jacobian(q) - np.array(s["jacobian"])).max())
        Mn = np.column_stack([ref.rnea(q, z, np.eye(7)[i], gravity=np.zeros(3)) for i in range(7)])
        em = max(em, np.abs(Mn - np.array(s["mass_matrix"])).max())
        et = max(et, np.abs(ref.rnea(q, qd, qdd) - s["tau"]).max())
        eg = max(eg, np.abs(ref.rnea(q, z, z) - s["gravity_torque"]).max())
    errs["numpy FK tool position, all samples"] = ep
    errs["numpy FK tool rotation, all samples"] = er
    errs["numpy Jacobian, all samples"] = ej
    errs["numpy mass matrix, all samples"] = em
    errs["numpy rnea tau, all samples"] = et
    errs["numpy gravity torque, all samples"] = eg

    ok = True
    print("self-checks (max abs error):")
    for k, v in errs.items():
        flag = "ok" if v < TOL else "FAIL"
        ok &= v < TOL
        print(f"  {k:45s} {v:.3e}  {flag}")
    if not ok:
        print("SELF-CHECK FAILED", file=sys.stderr)
        sys.exit(1)
    print("all self-checks passed")


if __name__ == "__main__":
    main()
