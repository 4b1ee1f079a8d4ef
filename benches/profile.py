#!/usr/bin/env python3
"""Shares of wall time by phase, by kind of work and in the line searches, from `perf script -F ip,sym` of a
`dexplore rrodm` run recorded with `perf record -g --call-graph dwarf` (one thread).

Usage: perf script -i perf.data -F ip,sym | python3 benches/profile.py LABEL >> benches/profile_rrodm.csv
Writes CSV rows `label,table,category,share` (share of samples, 0..1; no commas in names)."""
import re
import sys
from collections import Counter

PHASES = [  # outermost match wins (frames read from the root down)
    ("certificate (Jacobi test)", r"conjugate_point_test"),
    # Segments run on rayon's workers, whose stacks start at the closure: coarse Newton and the
    # refinement are told apart only where they run on the calling thread, so they are one phase.
    ("Newton and refinement (multiple shooting)", r"refine_chord|rrodm::refine\b|^refine \(inlined\)|shooting::shoot\b|^shoot \(inlined\)|shoot_either|shooting::evaluate"),
    ("direct method (iLQR)", r"direct::|descent_guess|refine_descent"),
    ("grid choice", r"adapted_grid"),
    ("kinematic motions", r"kinematic_motion|kinematic_guess|start_configuration|rrokm"),
    ("output (plots; files)", r"report::plot|write_rrodm|plotters|png::"),
]
ALLOC = r"malloc|free|calloc|realloc|_int_|memmove|memcpy|memset|consolidate|alloc::raw_vec|finish_grow|^_?mi_|mimalloc"
LINALG = r"matrixmultiply|Cholesky|cholesky|linalg::|lu::|LU<|QR|qr::|SymmetricEigen|eigen|schur|banded|BandLu|svd|determinant|Riccati"
# The trial steps: the direct method's line search (its rollouts under a trial feedforward) and
# the integrations without sensitivities under multiple shooting (Newton's damping test, the
# chord refinement: segments run on rayon's workers, whose stacks do not say which), functions
# of their own from this column on ("—" in older ones). The Jacobi test's own integration is not.
LINE_SEARCH = r"direct::line_search|shooting::damped_step|ode::integrate"
NOT_SEARCH = r"variation::"
KERNELS = r"dynamics::|kinematics::|measures::|task::|spatial::|pieces|state_terms|terminal_terms|terminal_cost|task_rate|num_dual|sincos|rotated_z|\bdci\b"


def classify(frames):
    phase = "other"
    for f in reversed(frames):  # root first
        hit = next((name for name, pat in PHASES if re.search(pat, f)), None)
        if hit:
            phase = hit
            break
    leaf = frames[0] if frames else ""
    # The chain from the leaf to the first dexplore frame says what the leaf works for.
    chain = []
    for f in frames:
        chain.append(f)
        if f.startswith("dexplore::") or "dexplore::" in f:
            break
    text = " ".join(chain)
    if re.search(ALLOC, leaf):
        kind = "allocation"
    elif re.search(r"ode::rk4|ode::propagate", chain[-1] if chain else ""):
        kind = "sensitivity propagation (RK4 stages; Φ products)"
    elif re.search(KERNELS, text) or "Dual" in text:
        kind = "right-hand side and derivatives (kinematics; dynamics; dual numbers)"
    elif re.search(LINALG, text) or "nalgebra" in text:
        kind = "linear algebra"
    else:
        kind = "other"
    trial = any(re.search(LINE_SEARCH, f) for f in frames) and not any(re.search(NOT_SEARCH, f) for f in frames)
    search = "trial steps (iLQR line search; Newton's damping test; chord refinement)" if trial else "the rest"
    return phase, kind, search


def main():
    label = sys.argv[1]
    phases, kinds, searches = Counter(), Counter(), Counter()
    frames, total = [], 0
    for line in list(sys.stdin) + [""]:
        line = line.strip()
        if not line:
            if frames:
                p, k, ls = classify(frames)
                phases[p] += 1
                kinds[k] += 1
                searches[ls] += 1
                total += 1
            frames = []
            continue
        parts = line.split(None, 1)
        frames.append(parts[1] if len(parts) > 1 else "")
    for table, c in (("phase", phases), ("kind", kinds), ("search", searches)):
        for name, count in c.most_common():
            print(f"{label},{table},{name},{count / total:.4f}")
    print(f"{label},samples,all,{total}")


if __name__ == "__main__":
    main()
