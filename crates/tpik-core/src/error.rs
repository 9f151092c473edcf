//! The typed errors of the core. Every fallible public function returns [`Error`].

use core::fmt;

/// Which argument of a call an [`Error`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Input {
    /// The task Jacobian of a level.
    Jacobian,
    /// The activation vector (or scalar activation) of a level.
    Activation,
    /// The reference rate of a level.
    Reference,
    /// The weights of the least-priority level.
    Weights,
    /// A scalar argument of a function (error value, time, ...).
    Value,
}

impl Input {
    fn name(self) -> &'static str {
        match self {
            Input::Jacobian => "jacobian",
            Input::Activation => "activation",
            Input::Reference => "reference",
            Input::Weights => "weights",
            Input::Value => "value",
        }
    }
}

/// Everything that can go wrong in the core, each naming what is wrong.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// An input holds NaN or an infinity.
    NonFinite {
        /// The level (0-based, in the order the levels were given), if the input belongs to one.
        level: Option<usize>,
        /// The argument.
        input: Input,
        /// Row of the offending entry.
        row: usize,
        /// Column of the offending entry (0 for vectors).
        col: usize,
    },
    /// An activation is outside `[0, 1]`.
    ActivationOutOfRange {
        /// The level (0-based).
        level: usize,
        /// The row of the activation.
        row: usize,
        /// The value given.
        value: f64,
    },
    /// A parameter is out of its domain.
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// Intermediate values of a level overflowed the scalar's range (inputs too large).
    Overflow {
        /// The level (0-based).
        level: usize,
    },
    /// A bounded eigen-decomposition did not converge (only on pathological input).
    NotConverged {
        /// The level (0-based).
        level: usize,
    },
    /// A level was given after the least-priority level, which must come last.
    LevelAfterLeastPriority {
        /// The level (0-based).
        level: usize,
    },
    /// A fixed-capacity container is full.
    Capacity {
        /// What is full.
        what: &'static str,
        /// Its capacity.
        capacity: usize,
    },
    /// A slice argument has the wrong length.
    WrongLength {
        /// The argument.
        name: &'static str,
        /// The length expected.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// More rows than a [`LevelRows`](crate::hierarchy::LevelRows) holds.
    TooManyRows {
        /// Its capacity `R`.
        capacity: usize,
    },
    /// More levels than the solver's report capacity `L`.
    TooManyLevels {
        /// The solver's capacity.
        capacity: usize,
    },
    /// A task's output came out NaN or infinite (or an activation outside `[0, 1]`): the
    /// state or the task's parameters are beyond what its arithmetic represents.
    TaskOutput {
        /// The task (its index in the controller), when a controller ran it.
        task: Option<usize>,
        /// What came out wrong: a Jacobian entry, an activation, a reference, or (`Value`)
        /// the task's variable.
        input: Input,
        /// The task's row.
        row: usize,
        /// The column of a Jacobian entry (0 otherwise).
        col: usize,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::NonFinite {
                level,
                input,
                row,
                col,
            } => {
                if let Some(l) = level {
                    write!(f, "level {l}: ")?;
                }
                write!(f, "{}[{row}, {col}] is NaN or infinite", input.name())
            }
            Error::ActivationOutOfRange { level, row, value } => write!(
                f,
                "level {level}: activation[{row}] = {value} is outside [0, 1]"
            ),
            Error::InvalidParameter {
                name,
                value,
                expected,
            } => write!(f, "parameter `{name}` = {value}: expected {expected}"),
            Error::Overflow { level } => write!(
                f,
                "level {level}: intermediate values overflow; scale the level's Jacobian and reference"
            ),
            Error::NotConverged { level } => write!(
                f,
                "level {level}: the bounded eigen-decomposition did not converge"
            ),
            Error::LevelAfterLeastPriority { level } => write!(
                f,
                "level {level}: given after the least-priority level, which must be the last"
            ),
            Error::Capacity { what, capacity } => {
                write!(f, "more {what} than the capacity of {capacity}")
            }
            Error::WrongLength {
                name,
                expected,
                got,
            } => write!(f, "`{name}` has {got} entries, expected {expected}"),
            Error::TooManyRows { capacity } => write!(
                f,
                "more rows than the level's capacity of {capacity}; raise its `R` parameter"
            ),
            Error::TooManyLevels { capacity } => write!(
                f,
                "more levels than the solver's capacity of {capacity}; raise its `L` parameter"
            ),
            Error::TaskOutput {
                task,
                input,
                row,
                col,
            } => {
                if let Some(t) = task {
                    write!(f, "task {t}: ")?;
                }
                write!(
                    f,
                    "its {}[{row}, {col}] came out NaN, infinite or out of range: the state or \
                     the task's parameters are beyond what it can compute with",
                    input.name()
                )
            }
        }
    }
}

impl core::error::Error for Error {}

/// Shorthand for results of the core.
pub type Result<T> = core::result::Result<T, Error>;

/// Checks that `x` is finite and returns it, or the error of an invalid parameter.
pub(crate) fn finite_param<T: crate::Real>(
    name: &'static str,
    x: T,
    expected: &'static str,
) -> Result<T> {
    if x.finite() {
        Ok(x)
    } else {
        Err(Error::InvalidParameter {
            name,
            value: x.to_f64(),
            expected,
        })
    }
}

/// Checks that `pose` is finite with a unit rotation (`|q|²` within 1e-4 of 1: rounding, not
/// a zero or garbage quaternion), or the error of an invalid parameter `name`.
pub(crate) fn check_pose<T: crate::Real>(
    name: &'static str,
    pose: &nalgebra::Isometry3<T>,
) -> Result<()> {
    let finite = pose.translation.vector.iter().all(|v| v.finite())
        && pose.rotation.coords.iter().all(|v| v.finite());
    if !finite {
        return Err(Error::InvalidParameter {
            name,
            value: f64::NAN,
            expected: "a finite pose",
        });
    }
    let n = pose.rotation.coords.norm_squared();
    if !((n - T::one()).abs() <= T::lit(1e-4)) {
        return Err(Error::InvalidParameter {
            name,
            value: n.to_f64(),
            expected: "a unit rotation quaternion (its squared norm is the value given)",
        });
    }
    Ok(())
}
