"""dexplore: redundancy resolution by kinematic and dynamic conditioning (Shao 1995).

Robots (built-in, URDF, DH), every dexterity measure of a batch of configurations, voxel
dexterity maps, and the RROKM, local and RRODM solvers, numpy arrays in and out. Each call runs
the same library function as the ``dexplore`` command line, with the GIL released while it
computes.

>>> import dexplore, numpy as np
>>> robot = dexplore.Robot.builtin("rediestro")
>>> m = robot.measures(np.zeros((10, robot.dof)))
>>> m["mass_matrix"].shape
(10, 7, 7)
"""

from ._dexplore import (
    Map,
    Measures,
    Motion,
    Robot,
    RrodmSolution,
    Scenario,
    SolverError,
    Sweep,
    local,
    map,
    robots,
    rrodm,
    rrokm,
    scenarios,
    sweep,
)

__all__ = [
    "Map",
    "Measures",
    "Motion",
    "Robot",
    "RrodmSolution",
    "Scenario",
    "SolverError",
    "Sweep",
    "local",
    "map",
    "robots",
    "rrodm",
    "rrokm",
    "scenarios",
    "sweep",
]
