//! `tpik.sim`: runs a tpik-sim scenario (the vehicle-manipulator in water, the kinematic and
//! dynamic control layers) and hands its samples back as numpy arrays.

use std::path::{Path, PathBuf};

use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyAny, PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use tpik_sim::log::{LogFormat, LogOptions};
use tpik_sim::scenario::BUILTIN_SCENARIOS;
use tpik_sim::{Scenario, SimError, Simulation, Summary};

use crate::errors::{type_error, value};
use crate::robot::to_matrix;

type Array1 = Py<PyArray1<f64>>;
type Array2 = Py<PyArray2<f64>>;

/// A run of a scenario: what was recorded at every kinematic-controller step (arrays with one
/// row per step, read-only), and what it came to.
#[pyclass(module = "tpik.sim", name = "Run", frozen)]
pub struct Run {
    /// Simulated time of every sample (s), shape (k,).
    #[pyo3(get)]
    time: Array1,
    /// Joint positions, (k, dof).
    #[pyo3(get)]
    q: Array2,
    /// Joint velocities, (k, dof).
    #[pyo3(get)]
    qdot: Array2,
    /// The kinematic controller's joint velocity reference, (k, dof).
    #[pyo3(get)]
    qdot_ref: Array2,
    /// The vehicle's pose (world ENU, homogeneous), (k, 4, 4).
    #[pyo3(get)]
    vehicle_pose: Py<PyArray3<f64>>,
    /// The vehicle's velocity (its frame FLU: linear, angular), (k, 6).
    #[pyo3(get)]
    vehicle_velocity: Array2,
    /// The vehicle velocity the dynamic layer was asked to track, (k, 6).
    #[pyo3(get)]
    vehicle_reference: Array2,
    /// The stack's manipulability (NaN without the task), (k,).
    #[pyo3(get)]
    manipulability: Array1,
    /// The goal frame's distance to its goal (m), (k,).
    #[pyo3(get)]
    ee_position_error: Array1,
    /// The goal frame's angle to its goal orientation (rad), (k,).
    #[pyo3(get)]
    ee_angle_error: Array1,
    /// Whether a new vision estimate arrived since the previous sample, (k,) bool.
    #[pyo3(get)]
    vision_update: Py<PyArray1<bool>>,
    /// The water current (world, m/s), (k, 3).
    #[pyo3(get)]
    current: Array2,
    /// Every thruster's thrust (N), (k, n_thrusters).
    #[pyo3(get)]
    thrusts: Array2,
    /// Every joint's torque (N m), (k, dof).
    #[pyo3(get)]
    torques: Array2,
    /// Every task's largest activation, (k,) each, in `task_names` order.
    activations: Vec<Array1>,
    /// Arm joint names, in the columns' order.
    #[pyo3(get)]
    joint_names: Vec<String>,
    /// Task names, the keys of `activations`.
    #[pyo3(get)]
    task_names: Vec<String>,
    /// Lower joint limits, (dof,).
    #[pyo3(get)]
    lower_limits: Array1,
    /// Upper joint limits, (dof,).
    #[pyo3(get)]
    upper_limits: Array1,
    /// Joint velocity limits, (dof,).
    #[pyo3(get)]
    velocity_limits: Array1,
    /// The stack's lowest allowed manipulability, or None without the task.
    #[pyo3(get)]
    manipulability_bound: Option<f64>,
    /// When the goal was reached to stay (s), or None.
    #[pyo3(get)]
    grasped_at: Option<f64>,
    /// Simulated time (s).
    #[pyo3(get)]
    simulated: f64,
    /// Wall-clock time of the run (s).
    #[pyo3(get)]
    wall_time: f64,
    /// The scenario's name.
    #[pyo3(get)]
    scenario: String,
    /// Its seed.
    #[pyo3(get)]
    seed: u64,
    summary: Summary,
    samples: usize,
}

/// Marks a numpy array read-only (a `Run` is frozen, its arrays too).
fn frozen<T>(a: Bound<'_, T>) -> PyResult<Py<T>> {
    a.as_any().getattr("flags")?.setattr("writeable", false)?;
    Ok(a.unbind())
}

fn column(py: Python<'_>, values: Vec<f64>) -> PyResult<Array1> {
    frozen(PyArray1::from_vec(py, values))
}

/// A (k, n) array from k rows of n values.
fn matrix<'a, R: AsRef<[f64]> + 'a>(
    py: Python<'_>,
    rows: impl ExactSizeIterator<Item = R>,
    n: usize,
) -> PyResult<Array2> {
    let k = rows.len();
    let mut flat = Vec::with_capacity(k * n);
    for r in rows {
        let r = r.as_ref();
        if r.len() != n {
            return Err(value(format!(
                "internal: a row of {} values where {n} were expected",
                r.len()
            )));
        }
        flat.extend_from_slice(r);
    }
    frozen(PyArray1::from_vec(py, flat).reshape([k, n])?)
}

impl Run {
    fn new(py: Python<'_>, run: tpik_sim::Run) -> PyResult<Self> {
        let s = &run.samples;
        let k = s.len();
        let dof = run.joint_names.len();
        let thrusters = s.first().map_or(0, |s| s.thrusts.len());
        let col = |f: &dyn Fn(&tpik_sim::Sample) -> f64| column(py, s.iter().map(f).collect());
        let mut poses = Vec::with_capacity(16 * k);
        for x in s {
            poses.extend(to_matrix(&x.vehicle_pose).iter().flatten());
        }
        let activations = (0..run.task_names.len())
            .map(|t| col(&|x| x.activations.get(t).copied().unwrap_or(f64::NAN)))
            .collect::<PyResult<Vec<_>>>()?;
        Ok(Self {
            time: col(&|x| x.time)?,
            q: matrix(py, s.iter().map(|x| &x.q), dof)?,
            qdot: matrix(py, s.iter().map(|x| &x.qdot), dof)?,
            qdot_ref: matrix(py, s.iter().map(|x| &x.qdot_reference), dof)?,
            vehicle_pose: frozen(PyArray1::from_vec(py, poses).reshape([k, 4, 4])?)?,
            vehicle_velocity: matrix(py, s.iter().map(|x| x.vehicle_velocity.as_slice()), 6)?,
            vehicle_reference: matrix(py, s.iter().map(|x| x.vehicle_reference.as_slice()), 6)?,
            manipulability: col(&|x| x.manipulability)?,
            ee_position_error: col(&|x| x.ee_position_error)?,
            ee_angle_error: col(&|x| x.ee_angle_error)?,
            vision_update: frozen(PyArray1::from_vec(
                py,
                s.iter().map(|x| x.vision_update).collect(),
            ))?,
            current: matrix(py, s.iter().map(|x| x.current.as_slice()), 3)?,
            thrusts: matrix(py, s.iter().map(|x| &x.thrusts), thrusters)?,
            torques: matrix(py, s.iter().map(|x| &x.torques), dof)?,
            activations,
            lower_limits: column(py, run.limits.iter().map(|l| l.0).collect())?,
            upper_limits: column(py, run.limits.iter().map(|l| l.1).collect())?,
            velocity_limits: column(py, run.limits.iter().map(|l| l.2).collect())?,
            joint_names: run.joint_names,
            task_names: run.task_names,
            manipulability_bound: run.manipulability_bound,
            grasped_at: run.grasped_at,
            simulated: run.simulated,
            wall_time: run.wall_time,
            scenario: run.scenario,
            seed: run.seed,
            summary: run.summary,
            samples: k,
        })
    }
}

#[pymethods]
impl Run {
    /// Every task's largest activation: task name → (k,) array (a new dict on every access).
    #[getter]
    fn activations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, a) in self.task_names.iter().zip(&self.activations) {
            d.set_item(name, a.bind(py))?;
        }
        Ok(d)
    }

    /// Whether the goal was met: reached and held (reach goals), or the RMS error within
    /// tolerance over the whole duration (hold goals).
    #[getter]
    fn success(&self) -> bool {
        self.summary.success
    }

    /// The figures the run is judged by (a new dict on every access): success, grasped_at,
    /// min_joint_margin, min_manipulability (after the 5 s transient), max_qdot_step,
    /// rms_error (after the scenario's settling time), final_error, final_angle_error (rad),
    /// max_closure_position / max_closure_angle, max_grip_position / max_grip_angle,
    /// max_internal_force / max_internal_moment (the hands' squeeze on the payload, N and
    /// N m) and max_commanded_relative_speed / max_commanded_relative_rate (the holding
    /// frames' relative twist `y` asks for) (with a payload, else None), peak_torque (N m)
    /// and peak_torque_joint, real_time_factor.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.summary;
        let d = PyDict::new(py);
        d.set_item("success", s.success)?;
        d.set_item("grasped_at", s.grasped_at)?;
        d.set_item("min_joint_margin", s.min_joint_margin)?;
        d.set_item("min_manipulability", s.min_manipulability)?;
        d.set_item("max_qdot_step", s.max_qdot_step)?;
        d.set_item("rms_error", s.rms_error)?;
        d.set_item("final_error", s.final_error)?;
        d.set_item("final_angle_error", s.final_angle_error)?;
        d.set_item("max_closure_position", s.max_closure_position)?;
        d.set_item("max_closure_angle", s.max_closure_angle)?;
        d.set_item("max_grip_position", s.max_grip_position)?;
        d.set_item("max_grip_angle", s.max_grip_angle)?;
        d.set_item("max_internal_force", s.max_internal_force)?;
        d.set_item("max_internal_moment", s.max_internal_moment)?;
        d.set_item(
            "max_commanded_relative_speed",
            s.max_commanded_relative_speed,
        )?;
        d.set_item("max_commanded_relative_rate", s.max_commanded_relative_rate)?;
        d.set_item("peak_torque", s.peak_torque.0)?;
        d.set_item("peak_torque_joint", s.peak_torque.1)?;
        d.set_item("real_time_factor", s.real_time_factor)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let grasped = self
            .grasped_at
            .map_or_else(|| "None".to_string(), |t| format!("{t:.2}"));
        format!(
            "Run(scenario='{}', seed={}, samples={}, simulated={:.2}, wall_time={:.2}, \
             success={}, grasped_at={grasped}, final_error={:.4})",
            self.scenario,
            self.seed,
            self.samples,
            self.simulated,
            self.wall_time,
            if self.summary.success {
                "True"
            } else {
                "False"
            },
            self.summary.final_error,
        )
    }
}

/// A Python value as a TOML value: bool, int, float, str, or a list (or tuple) of those.
pub(crate) fn toml_value(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return obj.extract::<i64>().map(toml::Value::Integer).map_err(|_| {
            value(format!(
                "`{key}`: {} does not fit a TOML integer (64-bit signed)",
                obj.repr()
                    .map_or_else(|_| "the value".into(), |r| r.to_string())
            ))
        });
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(obj.extract()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(obj.extract()?));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        return obj
            .try_iter()?
            .map(|item| toml_value(&item?, key))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array);
    }
    Err(type_error(format!(
        "`{key}`: cannot convert {} to a scenario value (bool, int, float, str, or a list of \
         those)",
        obj.get_type().name()?
    )))
}

/// Keyword overrides as scenario fields: the dotted path (`__` standing for `.`) and the
/// value.
pub(crate) fn override_fields(
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Vec<(String, toml::Value)>> {
    let mut out = Vec::new();
    if let Some(kw) = overrides {
        for (k, v) in kw.iter() {
            let key: String = k.extract()?;
            out.push((key.replace("__", "."), toml_value(&v, &key)?));
        }
    }
    Ok(out)
}

/// The `seed` argument as a scenario value (the scenario judges it, as any override).
struct Seed(toml::Value);

impl<'a, 'py> FromPyObject<'a, 'py> for Seed {
    type Error = PyErr;

    fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        toml_value(&obj, "seed").map(Seed)
    }
}

/// The scenario argument: a built-in name, or a path (str or os.PathLike).
pub(crate) fn scenario_name(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    if let Ok(s) = obj.extract::<String>() {
        return Ok(s);
    }
    let Ok(path) = obj.extract::<PathBuf>() else {
        return Err(type_error(format!(
            "`name` must be a scenario name or a path (str or os.PathLike), got {}",
            obj.get_type().name()?
        )));
    };
    path.to_str().map(str::to_string).ok_or_else(|| {
        value(format!(
            "`name`: the path {} is not valid UTF-8",
            path.display()
        ))
    })
}

/// Whether the log's MCAP file (a bag's, in its folder) starts and ends with MCAP's magic: a
/// log that was closed properly.
fn closed_log(path: &Path, format: LogFormat) -> bool {
    use std::io::{Read, Seek, SeekFrom};
    let path = tpik_sim::log::mcap_file(path, format);
    const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
    let ends = || -> std::io::Result<bool> {
        let mut f = std::fs::File::open(&path)?;
        let (mut head, mut tail) = ([0u8; 8], [0u8; 8]);
        f.read_exact(&mut head)?;
        f.seek(SeekFrom::End(-8))?;
        f.read_exact(&mut tail)?;
        Ok(f.metadata()?.len() >= 16 && &head == MAGIC && &tail == MAGIC)
    };
    ends().unwrap_or(false)
}

/// What went wrong before the run (loading) or during it (with the run so far).
enum Failure {
    Setup(SimError),
    Run {
        error: SimError,
        partial: Box<tpik_sim::Run>,
        duration: f64,
    },
}

/// A run of two agents carrying one object (a scenario with `[cooperation]`): one row per
/// control step, read-only arrays, agent a's column first.
#[pyclass(module = "tpik.sim", name = "CoopRun", frozen)]
pub struct CoopRun {
    /// Simulated time of every sample (s), shape (k,).
    #[pyo3(get)]
    time: Array1,
    /// The object's distance to its goal (m), (k,).
    #[pyo3(get)]
    position_error: Array1,
    /// The object's angle to its goal orientation (rad), (k,).
    #[pyo3(get)]
    angle_error: Array1,
    /// The internal force the two grippers exert on it (N), (k,).
    #[pyo3(get)]
    internal_force: Array1,
    /// The internal moment (N m), (k,).
    #[pyo3(get)]
    internal_moment: Array1,
    /// Each agent's hold factor (1 moving, 0 holding), (k, 2).
    #[pyo3(get)]
    hold: Array2,
    /// The age of each agent's newest message from its peer (s; inf before the first), (k, 2).
    #[pyo3(get)]
    peer_age: Array2,
    /// When the object came within tolerance of its goal to stay (s), or None.
    #[pyo3(get)]
    arrived_at: Option<f64>,
    /// The least distance of any joint of either agent from its limit (rad or m).
    #[pyo3(get)]
    min_joint_margin: f64,
    /// The largest |torque| / effort of any joint of either agent.
    #[pyo3(get)]
    max_torque_ratio: f64,
    /// Messages the link carried: (sent, lost, delivered).
    #[pyo3(get)]
    messages: (u64, u64, u64),
    /// Wall-clock time of the run (s).
    #[pyo3(get)]
    wall_time: f64,
}

#[pymethods]
impl CoopRun {
    /// Whether the object arrived.
    #[getter]
    fn success(&self) -> bool {
        self.arrived_at.is_some()
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "CoopRun(samples={}, arrived_at={:?})",
            self.time.bind(py).len().unwrap_or(0),
            self.arrived_at
        )
    }
}

impl CoopRun {
    fn new(py: Python<'_>, run: tpik_sim::cooperative::CoopRun) -> PyResult<Self> {
        let s = &run.samples;
        let col = |f: &dyn Fn(&tpik_sim::cooperative::CoopSample) -> f64| {
            column(py, s.iter().map(f).collect())
        };
        let pair = |f: &dyn Fn(&tpik_sim::cooperative::AgentSample) -> f64| {
            let rows: Vec<Vec<f64>> = s.iter().map(|x| x.agents.iter().map(f).collect()).collect();
            matrix(py, rows.iter().map(|r| r.as_slice()), 2)
        };
        Ok(Self {
            time: col(&|x| x.time)?,
            position_error: col(&|x| x.position_error)?,
            angle_error: col(&|x| x.angle_error)?,
            internal_force: col(&|x| x.internal_force)?,
            internal_moment: col(&|x| x.internal_moment)?,
            hold: pair(&|a| a.hold)?,
            peer_age: pair(&|a| a.peer_age)?,
            arrived_at: run.arrived_at,
            min_joint_margin: run.min_joint_margin(),
            max_torque_ratio: run.max_torque_ratio(),
            messages: (run.link.sent, run.link.lost, run.link.delivered),
            wall_time: run.wall_time,
        })
    }
}

/// Runs a scenario and returns its recorded samples as a :class:`Run`.
///
/// ``name`` is a built-in scenario (see :func:`scenarios`) or the path of a scenario TOML
/// file (whose paths are relative to it). ``seed`` seeds every random process (current,
/// sensors); ``duration`` (s) replaces the scenario's, ``None`` keeps it; ``log`` is the path
/// of the log to write or ``None``: with ``log_format="foxglove"`` an MCAP file (Foxglove's
/// schemas), with ``"ros2"`` a rosbag2 folder (``ros2 bag play``, RViz, PlotJuggler; the
/// ``rosbags`` package reads it without ROS). Any other keyword overrides the
/// scenario field at its dotted path, ``__`` standing for ``.`` (``current__mean=[0.2, 0, 0]``
/// sets ``current.mean``); values are bool, int, float, str, or lists of those (anything
/// else: ``TypeError``).
///
/// The GIL is released while the simulation runs, and Ctrl-C stops it
/// (``KeyboardInterrupt``). An unknown scenario or field, a bad value
/// or a diverging simulation raise ``ValueError``; an error during the run says how far it
/// got (and whether the partial log is a valid MCAP file), and the exception's ``run``
/// attribute holds the partial :class:`Run`. A scenario with two agents
/// (``cooperative_transport``) gives a :class:`CoopRun`.
#[pyfunction]
#[pyo3(
    signature = (name, seed = Seed(toml::Value::Integer(0)), duration = None, log = None, log_format = "foxglove", **overrides),
    text_signature = "(name, seed=0, duration=None, log=None, log_format='foxglove', **overrides)"
)]
fn run_scenario(
    py: Python<'_>,
    name: &Bound<'_, PyAny>,
    seed: Seed,
    duration: Option<f64>,
    log: Option<PathBuf>,
    log_format: &str,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Py<PyAny>> {
    let name = scenario_name(name)?;
    let format: LogFormat = log_format
        .parse()
        .map_err(|e: String| value(format!("`log_format`: {e}")))?;
    let mut fields: Vec<(String, toml::Value)> = vec![("seed".into(), seed.0)];
    if let Some(d) = duration {
        fields.push(("duration".into(), toml::Value::Float(d)));
    }
    fields.extend(override_fields(overrides)?);
    let scenario = Scenario::load(&name, &fields).map_err(|e| value(e.to_string().trim_end()))?;
    if scenario.cooperation.is_some() {
        let mut sim = tpik_sim::cooperative::CooperativeSimulation::new(scenario)
            .map_err(|e| value(e.to_string().trim_end()))?;
        sim.log_with(LogOptions { format, live: None });
        // Ctrl-C stops it at its next physics step, as a run of one robot
        let run = crate::campaign::interruptible(py, |stop| {
            sim.run_until(log.as_deref(), &mut |_| {}, stop)
        })?
        .map_err(|(e, _)| value(e.to_string().trim_end()))?;
        return Ok(Py::new(py, CoopRun::new(py, run)?)?.into_any());
    }
    // Ctrl-C stops the run at its next physics step and raises KeyboardInterrupt
    let result = crate::campaign::interruptible(py, |stop| {
        let scenario = Scenario::load(&name, &fields).map_err(Failure::Setup)?;
        let duration = scenario.duration;
        let mut sim = Simulation::new(scenario).map_err(Failure::Setup)?;
        sim.log_with(LogOptions { format, live: None });
        sim.run_until(log.as_deref(), &mut |_t| {}, stop)
            .map_err(|(error, partial)| Failure::Run {
                error,
                partial,
                duration,
            })
    })?;
    match result {
        Ok(run) => Ok(Py::new(py, Run::new(py, run)?)?.into_any()),
        Err(Failure::Setup(e)) => Err(value(e.to_string().trim_end())),
        Err(Failure::Run {
            error,
            partial,
            duration,
        }) => {
            let n = partial.samples.len();
            let mut message = format!(
                "{} (the run of scenario {:?} got to t = {:.3} s of {duration} s, {n} sample{}",
                error.to_string().trim_end(),
                partial.scenario,
                partial.simulated,
                if n == 1 { "" } else { "s" },
            );
            if let Some(path) = &log {
                // a log error before the first sample: the log was not created (a file
                // already there is someone else's)
                let created = !(matches!(error, SimError::Log(_)) && n == 0);
                if created && closed_log(path, format) {
                    message += &format!(
                        "; the partial log at {} is a valid {}",
                        path.display(),
                        match format {
                            LogFormat::Foxglove => "MCAP file",
                            LogFormat::Ros2 => "ROS 2 bag",
                        }
                    );
                } else {
                    message += &format!("; no valid log was written at {}", path.display());
                }
            }
            message.push(')');
            let err = PyValueError::new_err(message);
            err.value(py)
                .setattr("run", Py::new(py, Run::new(py, *partial)?)?)?;
            Err(err)
        }
    }
}

/// The built-in scenarios' names.
#[pyfunction]
fn scenarios() -> Vec<&'static str> {
    BUILTIN_SCENARIOS.to_vec()
}

/// Registers `tpik._tpik.sim` (also in `sys.modules`, so it can be imported by name).
pub(crate) fn register(parent: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = parent.py();
    let m = PyModule::new(py, "sim")?;
    m.add(
        "__doc__",
        "Simulations of the vehicle-manipulator in water (tpik-sim): scenarios run to numpy \
         arrays.",
    )?;
    m.add_class::<Run>()?;
    m.add_class::<CoopRun>()?;
    m.add_function(wrap_pyfunction!(run_scenario, &m)?)?;
    m.add_function(wrap_pyfunction!(scenarios, &m)?)?;
    crate::campaign::add(&m)?;
    parent.add_submodule(&m)?;
    py.import("sys")?
        .getattr("modules")?
        .set_item("tpik._tpik.sim", &m)?;
    Ok(())
}
