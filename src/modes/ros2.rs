//! `tpik --ros2`: the mission's simulated robot on ROS 2 (tpik-ros2's `robot`), driven by
//! whatever controller commands it over DDS.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use tpik::sim::Simulation;
use tpik_ros2::robot::{CommandCounts, RobotConfig, RosRobot};

use crate::Args;

/// Puts `sim`'s robot on the bus, waits for a controller, and hands the kinematic layer to
/// it; the run is paced (real time unless --speed). Returns the robot's command counts.
pub fn attach(sim: &mut Simulation, args: &Args) -> Result<Arc<CommandCounts>, String> {
    if !(args.command_timeout > 0.0 && args.command_timeout.is_finite()) {
        return Err(format!(
            "--command-timeout {}: expected a positive number of seconds",
            args.command_timeout
        ));
    }
    let wait = Duration::try_from_secs_f64(args.ros2_wait).map_err(|_| {
        format!(
            "--ros2-wait {}: expected seconds, 0 or more",
            args.ros2_wait
        )
    })?;
    let config = RobotConfig {
        frames: args.frames,
        world_frame: args.world_frame.clone(),
        domain_id: tpik_ros2::node::domain_id(args.domain_id)?,
        command_timeout: args.command_timeout,
        ..RobotConfig::default()
    };
    let domain = config.domain_id;
    let robot = RosRobot::new(sim, config).map_err(|e| e.to_string())?;
    println!(
        "tpik: the simulated robot is on ROS 2 (domain {domain}, frames {}): joint_states, odometry, \
         object_pose, /tf, /clock out; joint_velocity_commands, vehicle_velocity_command in",
        args.frames
    );
    if !wait.is_zero() {
        println!(
            "tpik: waiting for a controller (at most {:.0} s)",
            wait.as_secs_f64()
        );
        static STOP: AtomicBool = AtomicBool::new(false);
        let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::Relaxed));
        robot
            .wait_for_controller(wait, &STOP)
            .map_err(|e| e.to_string())?;
        println!("tpik: a controller is on the bus: running");
    }
    let counts = robot.counts();
    sim.drive_over(Box::new(robot));
    sim.pace(Some(args.speed.unwrap_or(1.0)));
    Ok(counts)
}

/// The robot's command counts, after the run.
pub fn report(counts: &CommandCounts) {
    let get = |c: &std::sync::atomic::AtomicU64| c.load(Ordering::Relaxed);
    println!(
        "ROS 2 commands:             {} joint, {} vehicle taken; {} refused, {} timeouts; {} messages published ({} failed)",
        get(&counts.joint_commands),
        get(&counts.vehicle_commands),
        get(&counts.refused),
        get(&counts.timeouts),
        get(&counts.published),
        get(&counts.publish_errors)
    );
}
