//! `import dexplore`: the library's robots, batch measures, maps and the RROKM, local and RRODM
//! solvers from Python, numpy arrays in and out. Every call runs the same library function as the
//! command line, with the GIL released while it computes; errors are Python exceptions with the
//! command line's one-line messages.

use dexplore::batch::{Backend, Precision};
use dexplore::scenario::Scenario;
use numpy::{IntoPyArray, PyArrayMethods, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;
use std::sync::Arc;

/// The allocator of the command line (src/main.rs), for the Rust side of every call.
#[global_allocator]
static ALLOCATOR: dexplore::allocator::Allocator = dexplore::allocator::Allocator;

pyo3::create_exception!(
    dexplore,
    SolverError,
    PyRuntimeError,
    "A solver that did not converge: `solver` names it, `reason` says why it stopped (IterationLimit, Stalled, SingularMatrix, Diverged, NoCandidate), `residual` and `iterations` how far it came."
);

/// The library's error as a Python exception: [`SolverError`] for a solver that did not
/// converge (with its residual and iterations), `OSError` for files, `RuntimeError` for the GPU,
/// `ValueError` for everything the input got wrong.
fn py_err(e: dexplore::Error) -> PyErr {
    let message = e.to_string();
    match e {
        dexplore::Error::NotConverged { solver, why, residual, iterations, tolerance, .. } => Python::attach(|py| {
            let err = SolverError::new_err(message);
            let v = err.value(py);
            let _ = v.setattr("solver", solver.to_string());
            let _ = v.setattr("reason", format!("{why:?}"));
            for (k, x) in [("residual", residual), ("tolerance", tolerance)] {
                let _ = v.setattr(k, x);
            }
            let _ = v.setattr("iterations", iterations);
            err
        }),
        dexplore::Error::BadNumber { value, .. } => Python::attach(|py| {
            let err = PyValueError::new_err(message);
            let _ = err.value(py).setattr("value", value);
            err
        }),
        dexplore::Error::Io { .. } => PyOSError::new_err(message),
        dexplore::Error::NoAdapter { .. } | dexplore::Error::Gpu { .. } => PyRuntimeError::new_err(message),
        _ => PyValueError::new_err(message),
    }
}

/// `data` as a numpy array of `shape` (no copy: the array takes the vector).
fn array<'py>(py: Python<'py>, data: Vec<f64>, shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    Ok(data.into_pyarray(py).reshape(shape.to_vec())?.into_any())
}

/// Rows of equal length as an (N, k) array.
fn rows<'py>(py: Python<'py>, rows: &[Vec<f64>], k: usize) -> PyResult<Bound<'py, PyAny>> {
    if let Some(r) = rows.iter().find(|r| r.len() != k) {
        return Err(PyValueError::new_err(format!("internal: a row of {} values where {k} were expected", r.len())));
    }
    array(py, rows.concat(), &[rows.len(), k])
}

/// A JSON-serializable value as Python objects (dicts, lists, floats; NaN as None).
fn to_python<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| PyValueError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Configurations from any array-like of real numbers, shape (n,) or (N, n): the values
/// (one copy, row-major) and whether a single configuration was given.
fn configurations(py: Python<'_>, q: &Bound<'_, PyAny>, n: usize) -> PyResult<(Vec<f64>, bool)> {
    let np = py.import("numpy")?;
    let a = np
        .call_method1("asarray", (q,))
        .map_err(|e| PyValueError::new_err(format!("q: not an array of numbers ({e})")))?;
    let dtype = a.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        return Err(PyValueError::new_err(format!(
            "q: dtype {} is not a real number type (joint values in rad or m)",
            dtype.str()?
        )));
    }
    let shape: Vec<usize> = a.getattr("shape")?.extract()?;
    let single = match shape.as_slice() {
        [k] if *k == n => true,
        [_, k] if *k == n => false,
        _ => {
            let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
            let shown = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
            return Err(PyValueError::new_err(format!(
                "q: shape {shown}, expected ({n},) or (N, {n}) for this {n}-joint robot"
            )));
        }
    };
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", np.getattr("float64")?)?;
    let c = np.call_method("ascontiguousarray", (a,), Some(&kwargs))?;
    let ro: PyReadonlyArrayDyn<f64> = c.extract()?;
    Ok((ro.as_slice()?.to_vec(), single))
}

fn backend(name: &str) -> PyResult<Backend> {
    Backend::parse(name).map_err(py_err)
}

fn precision(name: &str) -> PyResult<Precision> {
    Precision::parse(name).map_err(py_err)
}

/// A serial arm: a built-in, a URDF file or a DH table.
#[pyclass(name = "Robot", module = "dexplore", frozen)]
struct PyRobot {
    inner: Arc<dexplore::Robot>,
}

#[pymethods]
impl PyRobot {
    /// A built-in robot by name (`dexplore.robots()` lists them).
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Self> {
        match dexplore::robot::builtin(name) {
            Some(r) => Ok(Self { inner: Arc::new(r) }),
            None => Err(PyValueError::new_err(format!(
                "unknown built-in robot `{name}` (built-ins: {})",
                dexplore::robot::builtin_names().join(", ")
            ))),
        }
    }

    /// A robot from a URDF file: the chain from the root to `tip` (default: the last link);
    /// `task` (planar, position, pose) overrides the one chosen from the joint axes.
    #[staticmethod]
    #[pyo3(signature = (path, tip=None, task=None))]
    fn from_urdf(path: PathBuf, tip: Option<String>, task: Option<&str>) -> PyResult<Self> {
        Self::load(path, tip, task, &["urdf", "xml"])
    }

    /// A robot from a DH table (`.toml`, the format of the README).
    #[staticmethod]
    #[pyo3(signature = (path, task=None))]
    fn from_dh(path: PathBuf, task: Option<&str>) -> PyResult<Self> {
        Self::load(path, None, task, &["toml"])
    }

    /// Name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Number of joints n.
    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    /// The task: `planar`, `position` or `pose`.
    #[getter]
    fn task(&self) -> &'static str {
        self.inner.task.name()
    }

    /// Task-space dimension m.
    #[getter]
    fn task_dim(&self) -> usize {
        self.inner.task_dim()
    }

    /// Joint ranges, shape (n, 2) (rad or m): the limits, [−π, π] for a revolute joint without.
    #[getter]
    fn joint_limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let r = self.inner.joint_ranges();
        array(py, r.concat(), &[r.len(), 2])
    }

    /// Joint names.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Characteristic length L (m) of the normalized pose Jacobian, or None.
    #[getter]
    fn characteristic_length(&self) -> Option<f64> {
        self.inner.characteristic_length
    }

    /// Gravity in the base frame (m/s²), shape (3,).
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array(py, self.inner.gravity.iter().copied().collect(), &[3])
    }

    /// The home configuration, or None.
    #[getter]
    fn home<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.inner.home.clone().map(|h| array(py, h.clone(), &[h.len()])).transpose()
    }

    /// Every measure of SPEC §2 at configurations `q` (rad, m), shape (n,) or (N, n): a mapping
    /// of arrays (`position`, `m1`…`m4`, `cond_m`, `dci`, and with `matrices` also `rotation`,
    /// `jacobian` (N, m, n), `geometric_jacobian` (N, 6, n), `singular_values`, `mass_matrix`
    /// (N, n, n) and `gravity`), without the leading axis for a single configuration.
    /// `backend="cpu"` (default) computes everything in f64; `"gpu"`/`"auto"` run the scalar
    /// measures on the batch evaluator — a GPU adapter (`precision` f32 or f64) for `"gpu"`, a
    /// hardware GPU else the CPU's SIMD kernel for `"auto"` — and need `matrices=False`.
    #[pyo3(signature = (q, backend="cpu", precision="f32", matrices=None))]
    fn measures<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        backend: &str,
        precision: &str,
        matrices: Option<bool>,
    ) -> PyResult<Measures> {
        let (b, p) = (self::backend(backend)?, self::precision(precision)?);
        let matrices = matrices.unwrap_or(b == Backend::Cpu);
        let n = self.inner.dof();
        let (qs, single) = configurations(py, q, n)?;
        let robot = self.inner.clone();
        let batch =
            py.detach(move || dexplore::commands::measures_batch(&robot, &qs, b, p, matrices)).map_err(py_err)?;
        let count = batch.count;
        let lead = |rest: &[usize]| -> Vec<usize> {
            if single { rest.to_vec() } else { std::iter::once(count).chain(rest.iter().copied()).collect() }
        };
        let d = PyDict::new(py);
        d.set_item("position", array(py, batch.position, &lead(&[3]))?)?;
        for (k, v) in [
            ("m1", batch.m1),
            ("m2", batch.m2),
            ("m3", batch.m3),
            ("m4", batch.m4),
            ("cond_m", batch.cond_m),
            ("dci", batch.dci),
        ] {
            d.set_item(k, array(py, v, &lead(&[]))?)?;
        }
        if let Some(x) = batch.matrices {
            let (m, k) = (self.inner.task_dim(), self.inner.task_dim().min(n));
            d.set_item("rotation", array(py, x.rotation, &lead(&[3, 3]))?)?;
            d.set_item("jacobian", array(py, x.jacobian, &lead(&[m, n]))?)?;
            d.set_item("geometric_jacobian", array(py, x.geometric_jacobian, &lead(&[6, n]))?)?;
            d.set_item("singular_values", array(py, x.singular_values, &lead(&[k]))?)?;
            d.set_item("mass_matrix", array(py, x.mass_matrix, &lead(&[n, n]))?)?;
            d.set_item("gravity", array(py, x.gravity, &lead(&[n]))?)?;
        }
        Ok(Measures { data: d.unbind(), backend: batch.backend })
    }

    /// The robot as URDF text (gravity, L, home and the task are not part of a URDF).
    fn to_urdf(&self) -> String {
        dexplore::robot::to_urdf(&self.inner)
    }

    fn __repr__(&self) -> String {
        format!("Robot({:?}: {} joints, {} task)", self.inner.name, self.inner.dof(), self.inner.task.name())
    }
}

impl PyRobot {
    fn load(path: PathBuf, tip: Option<String>, task: Option<&str>, formats: &[&str]) -> PyResult<Self> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).unwrap_or_default();
        if !formats.contains(&ext.as_str()) {
            return Err(PyValueError::new_err(format!(
                "{}: expected a .{} file",
                path.display(),
                formats.join(" or .")
            )));
        }
        let task = task.map(dexplore::robot::Task::parse).transpose().map_err(py_err)?;
        let opts = dexplore::robot::LoadOptions { tip, task };
        let text = dexplore::input::read_input(&path, "robot file").map_err(py_err)?;
        let robot = dexplore::robot::parse_robot(&text, &path, &opts).map_err(py_err)?;
        Ok(Self { inner: Arc::new(robot) })
    }
}

/// The measures of a batch: a read-only mapping from name to numpy array.
#[pyclass(module = "dexplore", frozen)]
struct Measures {
    data: Py<PyDict>,
    /// What computed the scalar measures.
    #[pyo3(get)]
    backend: String,
}

#[pymethods]
impl Measures {
    fn __getitem__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        self.data.bind(py).get_item(key)?.ok_or_else(|| {
            pyo3::exceptions::PyKeyError::new_err(format!("{key}: not computed (keys: {})", self.keys(py).join(", ")))
        })
    }

    fn __getattr__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        self.data
            .bind(py)
            .get_item(key)?
            .ok_or_else(|| pyo3::exceptions::PyAttributeError::new_err(format!("Measures has no `{key}`")))
    }

    fn __contains__(&self, py: Python<'_>, key: &str) -> PyResult<bool> {
        self.data.bind(py).contains(key)
    }

    fn __len__(&self, py: Python<'_>) -> usize {
        self.data.bind(py).len()
    }

    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        PyList::new(py, self.keys(py))?.as_any().try_iter().map(|i| i.into_any())
    }

    /// The names computed.
    fn keys(&self, py: Python<'_>) -> Vec<String> {
        self.data.bind(py).keys().iter().filter_map(|k| k.extract().ok()).collect()
    }

    /// (name, array) pairs.
    fn items<'py>(&self, py: Python<'py>) -> Bound<'py, PyList> {
        self.data.bind(py).items()
    }

    /// A plain dict of the arrays.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.data.bind(py).copy()
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!("Measures({}; {})", self.keys(py).join(", "), self.backend)
    }
}

/// A scenario: a robot, a path, samples, a start and a method.
#[pyclass(name = "Scenario", module = "dexplore", frozen)]
struct PyScenario {
    inner: Arc<Scenario>,
}

#[pymethods]
impl PyScenario {
    /// A built-in scenario by name (`dexplore.scenarios()` lists them).
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Self> {
        match dexplore::scenario::builtin_scenario(name) {
            Some(s) => Ok(Self { inner: Arc::new(s) }),
            None => Err(PyValueError::new_err(format!(
                "unknown built-in scenario `{name}` (built-ins: {})",
                dexplore::scenario::builtin_scenario_names().join(", ")
            ))),
        }
    }

    /// A scenario from a TOML file (the format of the README).
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        let spec = path.to_str().ok_or_else(|| PyValueError::new_err("scenario path: not UTF-8"))?;
        if !path.exists() {
            return Err(PyOSError::new_err(format!("{}: no such file", path.display())));
        }
        Ok(Self { inner: Arc::new(dexplore::scenario::load_scenario(spec).map_err(py_err)?) })
    }

    /// The same scenario with `samples` equally spaced samples (shooting nodes for RRODM).
    fn with_samples(&self, samples: usize) -> PyResult<Self> {
        Ok(Self { inner: Arc::new((*self.inner).clone().with_samples(samples).map_err(py_err)?) })
    }

    /// Name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// The robot.
    #[getter]
    fn robot(&self) -> PyRobot {
        PyRobot { inner: Arc::new(self.inner.robot.clone()) }
    }

    /// Duration of the path (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.path.duration
    }

    /// The sample times (s).
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let t = self.inner.times();
        let k = t.len();
        array(py, t, &[k])
    }

    /// The scenario's method: `rrokm`, `rrodm` or a local method's name.
    #[getter]
    fn method(&self) -> String {
        match &self.inner.method {
            dexplore::scenario::Method::Rrokm(_) => "rrokm".into(),
            dexplore::scenario::Method::Rrodm(_) => "rrodm".into(),
            dexplore::scenario::Method::Local(o) => o.method.name().into(),
        }
    }

    fn __repr__(&self) -> String {
        format!("Scenario({:?}: {}, {} samples)", self.inner.name, self.inner.robot.name, self.inner.samples)
    }
}

/// The evaluator that finds a scenario's start configuration, as the command line chooses it.
fn start_evaluator(s: &Scenario, backend: Backend) -> PyResult<Box<dyn dexplore::batch::Evaluator>> {
    Ok(dexplore::commands::start_evaluator(s, backend, Precision::F32).map_err(py_err)?.0)
}

/// A kinematic motion (RROKM or a local method) with its per-sample measures.
#[pyclass(module = "dexplore", frozen, get_all)]
struct Motion {
    /// Sample times (s), (K,).
    t: Py<PyAny>,
    /// Joint values, (K, n).
    q: Py<PyAny>,
    /// Task coordinates x(q) (SPEC §7), (K, m).
    x: Py<PyAny>,
    /// Desired task coordinates, (K, m).
    xdes: Py<PyAny>,
    /// ‖x_d − f(q)‖∞ per sample (m), (K,).
    error: Py<PyAny>,
    /// M1–M4 per sample, (K,) each.
    m1: Py<PyAny>,
    m2: Py<PyAny>,
    m3: Py<PyAny>,
    m4: Py<PyAny>,
    /// RROKM: SQP iterations per sample (empty for local methods).
    iterations: Vec<usize>,
    /// Method name.
    method: String,
    /// Solve time (s), start search excluded.
    seconds: f64,
}

#[pymethods]
impl Motion {
    /// A pandas DataFrame, one row per sample (needs pandas).
    fn to_pandas<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        frame(slf.py(), slf.as_any(), &["t", "q", "x", "xdes", "error", "m1", "m2", "m3", "m4"])
    }

    fn __repr__(&self) -> String {
        format!("Motion({}, {:.1} ms)", self.method, self.seconds * 1e3)
    }
}

/// A DataFrame of the named attributes of `obj` (matrices become columns `name_1`, `name_2`, …).
fn frame<'py>(py: Python<'py>, obj: &Bound<'py, PyAny>, names: &[&str]) -> PyResult<Bound<'py, PyAny>> {
    let pandas = py
        .import("pandas")
        .map_err(|_| pyo3::exceptions::PyImportError::new_err("to_pandas() needs pandas: pip install pandas"))?;
    let columns = PyDict::new(py);
    for name in names {
        let a = obj.getattr(*name)?;
        let ndim: usize = a.getattr("ndim")?.extract()?;
        if ndim == 1 {
            columns.set_item(*name, a)?;
        } else {
            let k: usize = a.getattr("shape")?.get_item(1)?.extract()?;
            for j in 0..k {
                columns.set_item(format!("{name}_{}", j + 1), a.get_item((pyo3::types::PySlice::full(py), j))?)?;
            }
        }
    }
    pandas.call_method1("DataFrame", (columns,))
}

fn motion(py: Python<'_>, s: &Scenario, m: dexplore::commands::Motion) -> PyResult<Motion> {
    let r = dexplore::commands::motion_rows(&s.robot, s, &m);
    let (k, n, dim) = (m.t.len(), s.robot.dof(), r.x.first().map_or(0, |x| x.len()));
    let vecs =
        |v: &[nalgebra::DVector<f64>]| -> Vec<Vec<f64>> { v.iter().map(|x| x.iter().copied().collect()).collect() };
    let measure = |f: fn(&dexplore::measures::KinematicMeasures) -> f64| -> PyResult<Py<PyAny>> {
        Ok(array(py, r.measures.iter().map(f).collect(), &[k])?.unbind())
    };
    Ok(Motion {
        t: array(py, m.t.clone(), &[k])?.unbind(),
        q: rows(py, &m.q, n)?.unbind(),
        x: rows(py, &vecs(&r.x), dim)?.unbind(),
        xdes: rows(py, &vecs(&r.xdes), dim)?.unbind(),
        error: array(py, r.error.clone(), &[k])?.unbind(),
        m1: measure(|x| x.m1)?,
        m2: measure(|x| x.m2)?,
        m3: measure(|x| x.m3)?,
        m4: measure(|x| x.m4)?,
        iterations: m.iterations,
        method: m.method,
        seconds: m.seconds,
    })
}

/// RROKM along a scenario's path (SQP + BFGS per sample), optimizing `objective` (m1…m4; the
/// scenario's by default).
#[pyfunction]
#[pyo3(signature = (scenario, objective=None, backend="cpu"))]
fn rrokm(py: Python<'_>, scenario: &PyScenario, objective: Option<&str>, backend: &str) -> PyResult<Motion> {
    let s = scenario.inner.clone();
    let objective = objective.map(dexplore::measures::Measure::parse).transpose().map_err(py_err)?;
    let ev = start_evaluator(&s, self::backend(backend)?)?;
    let m = py.detach(|| dexplore::commands::run_rrokm(&s, objective, ev.as_ref())).map_err(py_err)?;
    motion(py, &s, m)
}

/// A chapter-2 local method along a scenario's path (`pinv`, … as `dexplore local --method`;
/// the scenario's own method by default).
#[pyfunction]
#[pyo3(signature = (scenario, method=None, backend="cpu"))]
fn local(py: Python<'_>, scenario: &PyScenario, method: Option<&str>, backend: &str) -> PyResult<Motion> {
    let s = scenario.inner.clone();
    let opts = match (&s.method, method) {
        (_, Some(name)) => dexplore::resolve::local::LocalOptions {
            method: dexplore::resolve::local::LocalMethod::by_name(name).map_err(py_err)?,
            ..Default::default()
        },
        (dexplore::scenario::Method::Local(o), None) => o.clone(),
        _ => return Err(PyValueError::new_err("method: required, the scenario is not a local-method scenario")),
    };
    let ev = start_evaluator(&s, self::backend(backend)?)?;
    let m = py.detach(|| dexplore::commands::run_local(&s, &opts, ev.as_ref())).map_err(py_err)?;
    motion(py, &s, m)
}

/// An RRODM solution: the motion on the integrator's grid, its figures and its certificate.
#[pyclass(module = "dexplore", frozen, get_all)]
struct RrodmSolution {
    /// Times (s), (K,).
    t: Py<PyAny>,
    /// Joint values, velocities, accelerations, (K, n).
    q: Py<PyAny>,
    qdot: Py<PyAny>,
    qddot: Py<PyAny>,
    /// Optimal torques τ* (4.51), (K, n).
    tau: Py<PyAny>,
    /// Task error e = x − x_d, (K, m).
    error: Py<PyAny>,
    /// DCI with the run's Q, with Q = I, and cond(M), (K,).
    dci: Py<PyAny>,
    dci_identity: Py<PyAny>,
    cond_m: Py<PyAny>,
    /// P = φ + ∫L dt.
    objective: f64,
    /// P's parts and figures of merit (the `metrics` of the command line's summary.json).
    metrics: Py<PyAny>,
    /// The Jacobi test in words: `local minimum`, or where the conjugate point is.
    certificate: String,
    /// True when the Jacobi test certifies a strict local minimum.
    certified: bool,
    /// Newton iterations, continuation steps included.
    iterations: usize,
    /// Final scaled residual max |Fᵢ|/(1 + |zᵢ|).
    residual: f64,
    /// How the guess was made.
    guess: String,
    /// Wall time of the whole solve, every attempt included (s).
    seconds: f64,
}

#[pymethods]
impl RrodmSolution {
    /// A pandas DataFrame, one row per time (needs pandas).
    fn to_pandas<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        frame(slf.py(), slf.as_any(), &["t", "q", "qdot", "qddot", "tau", "error", "dci", "dci_identity", "cond_m"])
    }

    fn __repr__(&self) -> String {
        format!("RrodmSolution(P = {:.6}, {}, {:.2} s)", self.objective, self.certificate, self.seconds)
    }
}

/// RRODM on a scenario: the TPBVP of SPEC §5 by multiple shooting from the direct method's guess,
/// refined and certified. `q_scale` multiplies the DCI weight Q (0: the thesis's run without
/// DCI); `gpu_seeds` first tries the best rollouts of the batch evaluator.
#[pyfunction]
#[pyo3(signature = (scenario, q_scale=None, gpu_seeds=false, backend="cpu"))]
fn rrodm(
    py: Python<'_>,
    scenario: &PyScenario,
    q_scale: Option<f64>,
    gpu_seeds: bool,
    backend: &str,
) -> PyResult<RrodmSolution> {
    let s = scenario.inner.clone();
    let b = self::backend(backend)?;
    let options = dexplore::commands::rrodm_options(&s, q_scale).map_err(py_err)?;
    let ev = start_evaluator(&s, b)?;
    let scorer = if gpu_seeds { Some(dexplore::batch::rollout_scorer(b).map_err(py_err)?.0) } else { None };
    let r = py
        .detach(|| {
            let so = dexplore::explore::seed::RrodmSeedOptions { reference: Some(options.seed), ..Default::default() };
            dexplore::commands::solve_rrodm_with(&s, options, ev.as_ref(), scorer.as_deref().map(|x| (x, &so)), &[])
        })
        .map_err(py_err)?;
    let (k, n, m) = (r.samples.len(), s.robot.dof(), s.robot.task_dim());
    let per = |f: fn(&dexplore::resolve::rrodm::RrodmSample) -> &Vec<f64>, w: usize| -> PyResult<Py<PyAny>> {
        Ok(rows(py, &r.samples.iter().map(|x| f(x).clone()).collect::<Vec<_>>(), w)?.unbind())
    };
    let scalar = |f: fn(&dexplore::resolve::rrodm::RrodmSample) -> f64| -> PyResult<Py<PyAny>> {
        Ok(array(py, r.samples.iter().map(f).collect(), &[k])?.unbind())
    };
    Ok(RrodmSolution {
        t: scalar(|x| x.t)?,
        q: per(|x| &x.q, n)?,
        qdot: per(|x| &x.qd, n)?,
        qddot: per(|x| &x.qdd, n)?,
        tau: per(|x| &x.tau, n)?,
        error: per(|x| &x.error, m)?,
        dci: scalar(|x| x.dci)?,
        dci_identity: scalar(|x| x.dci_identity)?,
        cond_m: scalar(|x| x.cond_m)?,
        objective: r.metrics.objective,
        metrics: to_python(py, &r.metrics)?.unbind(),
        certificate: dexplore::commands::describe_certificate(&r),
        certified: matches!(r.certificate, dexplore::solver::Certificate::LocalMinimum { .. }),
        iterations: r.run.total_iterations,
        residual: r.run.solution.report.residuals.last().copied().unwrap_or(f64::NAN),
        guess: r.run.guess.clone(),
        seconds: r.seconds_total,
    })
}

/// A voxel dexterity map: per reachable voxel, the best value of every measure.
#[pyclass(name = "Map", module = "dexplore", frozen, get_all)]
struct PyMap {
    /// Voxel centres (m), (K, 3).
    centres: Py<PyAny>,
    /// The best value of `measure` per voxel, (K,).
    best: Py<PyAny>,
    /// The measure `best` holds.
    measure: String,
    /// Best value per voxel of every measure (`m1`, `cond_j`, `m3`, `m4`, `dci`, `cond_m`).
    values: Py<PyAny>,
    /// The configuration with the best M3 per voxel, (K, n).
    best_m3_q: Py<PyAny>,
    /// Samples that fell in each voxel, (K,).
    counts: Py<PyAny>,
    /// Voxel edge (m).
    cell: f64,
    /// Configurations sampled.
    samples: u64,
    /// What evaluated the samples.
    backend: String,
}

/// A voxel map of `robot`'s workspace from `samples` quasi-random configurations (voxel edge
/// `cell`, 0.05 m by default), each voxel's best sample re-evaluated in f64; `polish` refines
/// each voxel's best M3 by SQP within the voxel (spatial tasks).
#[pyfunction(name = "map")]
#[pyo3(signature = (robot, cell=None, samples=1_000_000, polish=false, measure="m3", seed=1, backend="auto"))]
#[allow(clippy::too_many_arguments)]
fn voxel_map(
    py: Python<'_>,
    robot: &PyRobot,
    cell: Option<f64>,
    samples: u64,
    polish: bool,
    measure: &str,
    seed: u64,
    backend: &str,
) -> PyResult<PyMap> {
    use dexplore::explore::map::MapMeasure;
    let r = robot.inner.clone();
    let which = MapMeasure::parse(measure).map_err(py_err)?;
    let voxel = cell.unwrap_or(0.05);
    let cfg = dexplore::commands::MapConfig {
        measure: which,
        cell: Some(voxel),
        samples,
        seed,
        polish: false,
        ..Default::default()
    };
    cfg.check(&r).map_err(py_err)?;
    if polish && !matches!(r.task, dexplore::robot::Task::Position | dexplore::robot::Task::Pose) {
        return Err(PyValueError::new_err("polish: needs a spatial (position or pose) task"));
    }
    let (ev, why) = dexplore::batch::evaluator(self::backend(backend)?, Precision::F32).map_err(py_err)?;
    let described = format!("{} ({why})", ev.describe());
    let map = py
        .detach(|| -> dexplore::Result<_> {
            let opts = dexplore::explore::map::VoxelMapOptions { voxel, samples, seed };
            let mut map = dexplore::explore::map::voxel_map(&r, ev.as_ref(), &opts)?;
            if polish {
                dexplore::explore::map::polish(&r, &mut map)?;
            }
            Ok(map)
        })
        .map_err(py_err)?;
    let mut keys: Vec<[i32; 3]> = map.voxels.keys().copied().collect();
    keys.sort();
    let k = keys.len();
    let vox: Vec<&dexplore::explore::map::Voxel> = keys.iter().map(|i| &map.voxels[i]).collect();
    let values = PyDict::new(py);
    for (j, m) in MapMeasure::ALL.iter().enumerate() {
        values.set_item(m.name(), array(py, vox.iter().map(|v| v.best[j]).collect(), &[k])?)?;
    }
    let index = MapMeasure::ALL.iter().position(|m| *m == which).unwrap_or(2);
    Ok(PyMap {
        centres: array(py, keys.iter().flat_map(|i| map.center(*i)).collect(), &[k, 3])?.unbind(),
        best: array(py, vox.iter().map(|v| v.best[index]).collect(), &[k])?.unbind(),
        measure: which.name().into(),
        values: values.into_any().unbind(),
        best_m3_q: rows(py, &vox.iter().map(|v| v.best_m3_q.clone()).collect::<Vec<_>>(), r.dof())?.unbind(),
        counts: array(py, vox.iter().map(|v| v.count as f64).collect(), &[k])?.unbind(),
        cell: voxel,
        samples: map.samples,
        backend: described,
    })
}

/// A weight sweep's summary and points.
#[pyclass(module = "dexplore", frozen, get_all)]
struct Sweep {
    /// The sweep's summary.json as a dict.
    summary: Py<PyAny>,
    /// points.csv as a dict from column to numpy array (numbers) or list (text).
    points: Py<PyAny>,
    /// The folder written.
    out: PathBuf,
}

#[pymethods]
impl Sweep {
    /// points.csv as a pandas DataFrame (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pandas = py
            .import("pandas")
            .map_err(|_| pyo3::exceptions::PyImportError::new_err("to_pandas() needs pandas: pip install pandas"))?;
        pandas.call_method1("DataFrame", (self.points.bind(py),))
    }
}

/// RRODM over a grid of weight multipliers (`q=0.1:10:5;r=…`, as `dexplore sweep --grid`),
/// written to `out` (points.csv, pareto.csv, summary.json, plots); `resume` continues a killed
/// sweep in the same folder.
#[pyfunction]
#[pyo3(signature = (scenario, grid, out, resume=false, continuation=true, gpu_seeds=false, backend="auto"))]
#[allow(clippy::too_many_arguments)]
fn sweep(
    py: Python<'_>,
    scenario: &PyScenario,
    grid: &str,
    out: PathBuf,
    resume: bool,
    continuation: bool,
    gpu_seeds: bool,
    backend: &str,
) -> PyResult<Sweep> {
    let cfg = dexplore::commands::SweepConfig {
        scenario: (*scenario.inner).clone(),
        grid: dexplore::explore::sweep::Grid::parse(grid).map_err(py_err)?,
        shard: (0, 1),
        resume,
        continuation,
        gpu_seeds,
    };
    let scorer = if gpu_seeds {
        Some(dexplore::batch::rollout_scorer(self::backend(backend)?).map_err(py_err)?.0)
    } else {
        None
    };
    let summary = py.detach(|| dexplore::commands::sweep(&cfg, scorer.as_deref(), &out)).map_err(py_err)?;
    let (head, table) = dexplore::commands::read_points(&out.join("points.csv")).map_err(py_err)?;
    let fields: Vec<Vec<String>> = table.iter().map(|p| p.fields()).collect();
    let points = PyDict::new(py);
    for (j, h) in head.iter().enumerate() {
        let text: Vec<&str> = fields.iter().map(|f| f[j].as_str()).collect();
        let numbers: Option<Vec<f64>> =
            text.iter().map(|x| if x.is_empty() { Some(f64::NAN) } else { x.parse().ok() }).collect();
        match numbers {
            Some(v) if h != "guess" && h != "certificate" => points.set_item(h, array(py, v, &[table.len()])?)?,
            _ => points.set_item(h, text)?,
        }
    }
    Ok(Sweep { summary: to_python(py, &summary)?.unbind(), points: points.into_any().unbind(), out })
}

/// For benches/python_measures.py: the wall time of each of `repeats` calls of the Rust API
/// `measures_batch` on `q` (full measure set, CPU), timed inside Rust with the batch already in
/// a Rust vector: what the same batch costs without Python.
#[pyfunction]
fn _time_measures_batch(py: Python<'_>, robot: &PyRobot, q: &Bound<'_, PyAny>, repeats: usize) -> PyResult<Vec<f64>> {
    let (qs, _) = configurations(py, q, robot.inner.dof())?;
    let r = robot.inner.clone();
    py.detach(|| {
        (0..repeats)
            .map(|_| {
                let t = std::time::Instant::now();
                let b = dexplore::commands::measures_batch(&r, &qs, Backend::Cpu, Precision::F64, true)?;
                std::hint::black_box(b);
                Ok(t.elapsed().as_secs_f64())
            })
            .collect::<dexplore::Result<Vec<f64>>>()
    })
    .map_err(py_err)
}

/// The built-in robots' names.
#[pyfunction]
fn robots() -> Vec<&'static str> {
    dexplore::robot::builtin_names()
}

/// The built-in scenarios' names.
#[pyfunction]
fn scenarios() -> Vec<&'static str> {
    dexplore::scenario::builtin_scenario_names()
}

#[pymodule]
fn _dexplore(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRobot>()?;
    m.add_class::<Measures>()?;
    m.add_class::<PyScenario>()?;
    m.add_class::<Motion>()?;
    m.add_class::<RrodmSolution>()?;
    m.add_class::<PyMap>()?;
    m.add_class::<Sweep>()?;
    m.add_function(wrap_pyfunction!(rrokm, m)?)?;
    m.add_function(wrap_pyfunction!(local, m)?)?;
    m.add_function(wrap_pyfunction!(rrodm, m)?)?;
    m.add_function(wrap_pyfunction!(voxel_map, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(robots, m)?)?;
    m.add_function(wrap_pyfunction!(_time_measures_batch, m)?)?;
    m.add_function(wrap_pyfunction!(scenarios, m)?)?;
    m.add("SolverError", m.py().get_type::<SolverError>())?;
    Ok(())
}
