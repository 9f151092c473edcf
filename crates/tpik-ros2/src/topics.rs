//! Topic names (each remappable) and the QoS profiles the node and the simulated robot use,
//! as ROS 2 users expect them: sensor data best effort (a best-effort subscription also takes
//! a reliable publisher's), commands and diagnostics reliable, `robot_description` reliable
//! and transient local (robot_state_publisher's: a late subscriber still gets it).

use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};

/// The node's topics, by role.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Topics {
    /// In: `sensor_msgs/JointState`.
    pub joint_states: String,
    /// In: `nav_msgs/Odometry`.
    pub odometry: String,
    /// In: `geometry_msgs/PoseStamped` of the object.
    pub object_pose: String,
    /// In (with `--robot-description`): `std_msgs/String`, the URDF.
    pub robot_description: String,
    /// In: `std_msgs/String`, the name of the stack's action to switch to.
    pub action: String,
    /// Out: `std_msgs/Float64MultiArray`, the arm's joint velocities.
    pub joint_commands: String,
    /// Out: `geometry_msgs/TwistStamped`, the vehicle's body velocity reference.
    pub vehicle_command: String,
    /// Out: `diagnostic_msgs/DiagnosticArray`.
    pub diagnostics: String,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            joint_states: "joint_states".into(),
            odometry: "odometry".into(),
            object_pose: "object_pose".into(),
            robot_description: "robot_description".into(),
            action: "tpik/action".into(),
            joint_commands: "joint_velocity_commands".into(),
            vehicle_command: "vehicle_velocity_command".into(),
            diagnostics: "tpik/diagnostics".into(),
        }
    }
}

impl Topics {
    /// Every topic by its default name, as `(name, field)`.
    fn fields(&mut self) -> [(&'static str, &mut String); 8] {
        [
            ("joint_states", &mut self.joint_states),
            ("odometry", &mut self.odometry),
            ("object_pose", &mut self.object_pose),
            ("robot_description", &mut self.robot_description),
            ("tpik/action", &mut self.action),
            ("joint_velocity_commands", &mut self.joint_commands),
            ("vehicle_velocity_command", &mut self.vehicle_command),
            ("tpik/diagnostics", &mut self.diagnostics),
        ]
    }

    /// Applies `FROM:=TO` (ROS's remapping syntax; FROM a default name, with or without its
    /// leading slash).
    pub fn remap(&mut self, rule: &str) -> Result<(), String> {
        let (from, to) = rule
            .split_once(":=")
            .ok_or_else(|| format!("--remap {rule:?}: expected FROM:=TO"))?;
        let (from, to) = (from.trim().trim_start_matches('/'), to.trim());
        if to.is_empty() {
            return Err(format!("--remap {rule:?}: the new name is empty"));
        }
        let mut names = Vec::new();
        for (name, field) in self.fields() {
            if name == from {
                *field = to.to_owned();
                return Ok(());
            }
            names.push(name);
        }
        Err(format!(
            "--remap {rule:?}: no topic {from:?} (the topics: {})",
            names.join(", ")
        ))
    }
}

/// Sensor data in: best effort, the last 10 kept (each one is checked and counted).
pub fn sensor() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::BestEffort)
        .history(History::KeepLast { depth: 10 })
}

/// Commands, requests and diagnostics: reliable, the last 10 kept; a publisher whose send
/// window is full of unacknowledged samples fails at once (counted) rather than stall the
/// loop (ros2-client's default waits 100 ms).
pub fn command() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Fail,
        })
        .history(History::KeepLast { depth: 10 })
}

/// `robot_description`: reliable, transient local, the last one kept.
pub fn latched() -> QosProfile {
    command()
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_as_the_book_lists_them() {
        let s = sensor();
        assert_eq!(
            (s.reliability, s.history, s.durability),
            (
                Reliability::BestEffort,
                History::KeepLast { depth: 10 },
                Durability::Volatile
            )
        );
        let c = command();
        assert_eq!(
            (c.reliability, c.history, c.durability),
            (
                Reliability::Reliable {
                    when_full: WhenFull::Fail
                },
                History::KeepLast { depth: 10 },
                Durability::Volatile
            )
        );
        let l = latched();
        assert_eq!(
            (l.reliability, l.history, l.durability),
            (
                c.reliability,
                History::KeepLast { depth: 1 },
                Durability::TransientLocal
            )
        );
    }

    #[test]
    fn remaps_by_default_name() {
        let mut t = Topics::default();
        t.remap("joint_states:=/arm/joint_states").unwrap();
        t.remap("/tpik/diagnostics:=diag").unwrap();
        assert_eq!(t.joint_states, "/arm/joint_states");
        assert_eq!(t.diagnostics, "diag");
        let e = t.remap("joints:=x").unwrap_err();
        assert!(
            e.contains("no topic \"joints\"") && e.contains("object_pose"),
            "{e}"
        );
        assert!(t.remap("joint_states").unwrap_err().contains("FROM:=TO"));
        assert!(t.remap("odometry:=").unwrap_err().contains("empty"));
    }
}
