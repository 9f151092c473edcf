//! `diagnostic_msgs`: the node's state, every task's activation and every level's report.

use serde::{Deserialize, Serialize};

use super::{Header, Typed};

/// `diagnostic_msgs/KeyValue`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// The key.
    pub key: String,
    /// The value, as text.
    pub value: String,
}

/// `diagnostic_msgs/DiagnosticStatus`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// [`OK`], [`WARN`], [`ERROR`] or [`STALE`].
    pub level: u8,
    /// What it is about.
    pub name: String,
    /// A human-readable summary.
    pub message: String,
    /// The hardware it is about.
    pub hardware_id: String,
    /// The values.
    pub values: Vec<KeyValue>,
}

/// `DiagnosticStatus.OK`.
pub const OK: u8 = 0;
/// `DiagnosticStatus.WARN`.
pub const WARN: u8 = 1;
/// `DiagnosticStatus.ERROR`.
pub const ERROR: u8 = 2;
/// `DiagnosticStatus.STALE`.
pub const STALE: u8 = 3;

/// `diagnostic_msgs/DiagnosticArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Stamp.
    pub header: Header,
    /// The statuses.
    pub status: Vec<DiagnosticStatus>,
}

impl Typed for DiagnosticArray {
    const TYPE: (&'static str, &'static str) = ("diagnostic_msgs", "DiagnosticArray");
}
