"""Type stubs of the native module (python/src/lib.rs)."""

from os import PathLike
from typing import Any, Iterator, Literal, Optional, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike[str]]
_Backend = Literal["auto", "cpu", "gpu"]
_Array = npt.NDArray[np.float64]

class SolverError(RuntimeError):
    """A solver that did not converge."""

    solver: str
    reason: Literal["IterationLimit", "Stalled", "SingularMatrix", "Diverged", "NoCandidate"]
    residual: float
    tolerance: float
    iterations: int

class Robot:
    """A serial arm: a built-in, a URDF file or a DH table."""

    @staticmethod
    def builtin(name: str) -> Robot: ...
    @staticmethod
    def from_urdf(path: _Path, tip: Optional[str] = None, task: Optional[str] = None) -> Robot: ...
    @staticmethod
    def from_dh(path: _Path, task: Optional[str] = None) -> Robot: ...
    @property
    def name(self) -> str: ...
    @property
    def dof(self) -> int: ...
    @property
    def task(self) -> Literal["planar", "position", "pose"]: ...
    @property
    def task_dim(self) -> int: ...
    @property
    def joint_limits(self) -> _Array:
        """(n, 2): lower, upper (rad or m)."""
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def characteristic_length(self) -> Optional[float]: ...
    @property
    def gravity(self) -> _Array: ...
    @property
    def home(self) -> Optional[_Array]: ...
    def measures(
        self,
        q: npt.ArrayLike,
        backend: _Backend = "cpu",
        precision: Literal["f32", "f64"] = "f32",
        matrices: Optional[bool] = None,
    ) -> Measures:
        """Every measure at q of shape (n,) or (N, n) (rad, m)."""
    def to_urdf(self) -> str: ...

class Measures:
    """Arrays by name: position, m1, m2, m3, m4, cond_m, dci; with matrices also rotation,
    jacobian, geometric_jacobian, singular_values, mass_matrix, gravity."""

    backend: str
    position: _Array
    m1: _Array
    m2: _Array
    m3: _Array
    m4: _Array
    cond_m: _Array
    dci: _Array
    rotation: _Array
    jacobian: _Array
    geometric_jacobian: _Array
    singular_values: _Array
    mass_matrix: _Array
    gravity: _Array
    def __getitem__(self, key: str) -> _Array: ...
    def __contains__(self, key: str) -> bool: ...
    def __len__(self) -> int: ...
    def __iter__(self) -> Iterator[str]: ...
    def keys(self) -> list[str]: ...
    def items(self) -> list[tuple[str, _Array]]: ...
    def to_dict(self) -> dict[str, _Array]: ...

class Scenario:
    @staticmethod
    def builtin(name: str) -> Scenario: ...
    @staticmethod
    def from_file(path: _Path) -> Scenario: ...
    def with_samples(self, samples: int) -> Scenario: ...
    @property
    def name(self) -> str: ...
    @property
    def robot(self) -> Robot: ...
    @property
    def duration(self) -> float: ...
    @property
    def times(self) -> _Array: ...
    @property
    def method(self) -> str: ...

class Motion:
    t: _Array
    q: _Array
    x: _Array
    xdes: _Array
    error: _Array
    m1: _Array
    m2: _Array
    m3: _Array
    m4: _Array
    iterations: list[int]
    method: str
    seconds: float
    def to_pandas(self) -> Any: ...

class RrodmSolution:
    t: _Array
    q: _Array
    qdot: _Array
    qddot: _Array
    tau: _Array
    error: _Array
    dci: _Array
    dci_identity: _Array
    cond_m: _Array
    objective: float
    metrics: dict[str, Any]
    certificate: str
    certified: bool
    iterations: int
    residual: float
    guess: str
    seconds: float
    def to_pandas(self) -> Any: ...

class Map:
    centres: _Array
    best: _Array
    measure: str
    values: dict[str, _Array]
    best_m3_q: _Array
    counts: _Array
    cell: float
    samples: int
    backend: str

class Sweep:
    summary: dict[str, Any]
    points: dict[str, Union[_Array, list[str]]]
    out: PathLike[str]
    def to_pandas(self) -> Any: ...

def rrokm(scenario: Scenario, objective: Optional[str] = None, backend: _Backend = "cpu") -> Motion: ...
def local(scenario: Scenario, method: Optional[str] = None, backend: _Backend = "cpu") -> Motion: ...
def rrodm(
    scenario: Scenario, q_scale: Optional[float] = None, gpu_seeds: bool = False, backend: _Backend = "cpu"
) -> RrodmSolution: ...
def map(
    robot: Robot,
    cell: Optional[float] = None,
    samples: int = 1_000_000,
    polish: bool = False,
    measure: str = "m3",
    seed: int = 1,
    backend: _Backend = "auto",
) -> Map: ...
def sweep(
    scenario: Scenario,
    grid: str,
    out: _Path,
    resume: bool = False,
    continuation: bool = True,
    gpu_seeds: bool = False,
    backend: _Backend = "auto",
) -> Sweep: ...
def robots() -> list[str]: ...
def scenarios() -> list[str]: ...
