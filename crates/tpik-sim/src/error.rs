//! What can go wrong building or running a simulation, each naming its cause.

use std::fmt;

use tpik_core::dynamic::AnyError;
use tpik_core::model::urdf::UrdfError;

use crate::log::LogError;

/// A simulation error.
#[derive(Debug)]
pub enum SimError {
    /// A file that cannot be read.
    Io {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// A TOML file that does not parse (unknown fields included).
    Parse {
        /// The file.
        file: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A URDF the simulator cannot build (e.g. a moving body without inertia).
    Urdf(UrdfError),
    /// The controller's model or stack.
    Model(AnyError),
    /// A body's hydrodynamic parameters.
    Hydrodynamics {
        /// The side file.
        file: String,
        /// The body.
        body: String,
        /// The field.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A scenario value.
    Scenario {
        /// The scenario (file or name).
        scenario: String,
        /// The field, e.g. `current.mean`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A parameter of a component (thrusters, controllers, sensors).
    Invalid {
        /// The component and parameter, e.g. `thruster "heave_bow" max_thrust`.
        what: String,
        /// What is wrong.
        message: String,
    },
    /// The simulation's state stopped being finite.
    Diverged {
        /// Simulated time (s).
        time: f64,
        /// Where, e.g. `velocity of body "wrist_b"`.
        what: String,
    },
    /// The run was stopped from outside ([`crate::Simulation::run_until`]).
    Stopped {
        /// Simulated time (s).
        time: f64,
    },
    /// The log.
    Log(LogError),
    /// The kinematic control layer in another process (hardware in the loop) failed.
    Remote {
        /// Simulated time (s).
        time: f64,
        /// What went wrong.
        message: String,
    },
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, message } => write!(f, "{path}: {message}"),
            Self::Parse { file, message } => write!(f, "{file}: {message}"),
            Self::Urdf(e) => write!(f, "{e}"),
            Self::Model(e) => write!(f, "{e}"),
            Self::Hydrodynamics {
                file,
                body,
                field,
                message,
            } => write!(f, "{file}: body \"{body}\", {field}: {message}"),
            Self::Scenario {
                scenario,
                field,
                message,
            } => write!(f, "scenario {scenario}, {field}: {message}"),
            Self::Invalid { what, message } => write!(f, "{what}: {message}"),
            Self::Diverged { time, what } => write!(
                f,
                "the simulation diverged at t = {time:.3} s: the {what} is not finite"
            ),
            Self::Stopped { time } => write!(f, "the run was stopped at t = {time:.3} s"),
            Self::Log(e) => write!(f, "log: {e}"),
            Self::Remote { time, message } => {
                write!(f, "the remote controller, at t = {time:.3} s: {message}")
            }
        }
    }
}

impl std::error::Error for SimError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Urdf(e) => Some(e),
            Self::Model(e) => Some(e),
            Self::Log(e) => Some(e),
            _ => None,
        }
    }
}

impl From<LogError> for SimError {
    fn from(e: LogError) -> Self {
        Self::Log(e)
    }
}

impl From<AnyError> for SimError {
    fn from(e: AnyError) -> Self {
        Self::Model(e)
    }
}

impl From<UrdfError> for SimError {
    fn from(e: UrdfError) -> Self {
        Self::Urdf(e)
    }
}

/// A parameter check: `Err(SimError::Invalid)` unless `ok`.
pub(crate) fn ensure(ok: bool, what: impl Into<String>, message: &str) -> Result<(), SimError> {
    if ok {
        Ok(())
    } else {
        Err(SimError::Invalid {
            what: what.into(),
            message: message.into(),
        })
    }
}
