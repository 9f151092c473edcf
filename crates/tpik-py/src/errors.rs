//! Errors of the core as Python exceptions: `ValueError` naming what is wrong.

use pyo3::PyErr;
use pyo3::exceptions::{PyTypeError, PyValueError};

pub(crate) fn core(e: tpik_core::Error) -> PyErr {
    PyValueError::new_err(e.to_string())
}

pub(crate) fn value(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

pub(crate) fn type_error(message: impl Into<String>) -> PyErr {
    PyTypeError::new_err(message.into())
}

pub(crate) fn display(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A model or stack error as Python names things: a task given to `Controller(robot, levels)`
/// is `levels[i][j] (Task.kind)`, a task's own `rows` is `Task.kind`; a stack file keeps its
/// file and element.
pub(crate) fn any(e: tpik_core::dynamic::AnyError) -> PyErr {
    if let tpik_core::dynamic::AnyError::Config(c) = &e
        && (c.file == "<python>" || c.file == "<task>")
    {
        let place = python_place(&c.element, c.file == "<task>");
        let field = if c.field.is_empty() {
            String::new()
        } else {
            format!(", `{}`", c.field)
        };
        return value(format!("{place}{field}: {}", c.message));
    }
    display(e)
}

/// `level L ("name"), task T (kind)` as `levels[L-1][T-1] (Task.kind)`, or `Task.kind`.
fn python_place(element: &str, alone: bool) -> String {
    let parse = || -> Option<(usize, usize, &str)> {
        let rest = element.strip_prefix("level ")?;
        let (level, rest) = rest.split_once(' ')?;
        let (_, rest) = rest.rsplit_once("), task ")?;
        let (task, rest) = rest.split_once(" (")?;
        let kind = rest.strip_suffix(')')?;
        Some((level.parse().ok()?, task.parse().ok()?, kind))
    };
    match parse() {
        Some((_, _, kind)) if alone => format!("Task.{kind}"),
        Some((level, task, kind)) if level > 0 && task > 0 => {
            format!("levels[{}][{}] (Task.{kind})", level - 1, task - 1)
        }
        _ => element.to_string(),
    }
}
