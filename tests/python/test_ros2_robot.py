"""The simulator as a ROS 2 robot (`tpik --ros2`), against a real ROS 2 (rclpy):
- the TRIDENT mission as two processes over DDS, `tpik --ros2` and `tpik-ros2`, an rclpy
  monitor recording: the grasp within 0.5 s of the in-process run's, no joint past a limit;
- the simulated I-AUV driven by a small controller written here in rclpy (not tpik), in
  NED/FRD: the sim is a generic ROS 2 robot.
"""

from __future__ import annotations

import math
import re
import subprocess

import numpy as np
import tpik
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from ros2_peer import HANG, LATCHED, RELIABLE, ROOT, SENSOR, Peer, new_domain, start, stop
from rosgraph_msgs.msg import Clock
from rust_examples import binary
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import String as Text

URDF = ROOT / "urdf" / "trident.urdf"


def grasp_time(out: str) -> float:
    m = re.search(r"grasped:\s+yes, at t = ([0-9.]+) s", out)
    assert m, out
    return float(m.group(1))


def test_the_mission_runs_as_two_processes_over_dds(tmp_path):
    in_process = subprocess.run(
        binary("tpik") + ["--no-log", "--no-plots", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=HANG,
    )  # fmt: skip
    assert in_process.returncode == 0, in_process.stdout + in_process.stderr
    t_in_process = grasp_time(in_process.stdout)
    domain = new_domain()
    peer = Peer(domain, "monitor")
    states = peer.record(JointState, "joint_states", SENSOR)
    commands = peer.record(Float64MultiArray, "joint_velocity_commands")
    clock = peer.record(Clock, "/clock", SENSOR)
    description = peer.record(Text, "robot_description", LATCHED)
    node_log, sim_log = tmp_path / "node.log", tmp_path / "sim.log"
    # the controller first: the simulator waits for it before its clock starts
    node = start(
        binary("tpik-ros2")
        + ["--domain-id", str(domain), "--action", "grasp", "--duration", str(HANG)],
        node_log,
    )
    sim = start(
        binary("tpik") + ["--ros2", "--domain-id", str(domain), "--no-log", "--no-plots",
                          "--out", str(tmp_path)],
        sim_log,
    )  # fmt: skip
    try:
        peer.wait("the mission's end", lambda: sim.poll() is not None, bound=3 * HANG)
    finally:
        peer.spin(0.2)
        sim_out = stop(sim, sim_log)
        node_out = stop(node, node_log)
        peer.close()
    assert sim.returncode == 0, sim_out
    t_dds = grasp_time(sim_out)
    assert abs(t_dds - t_in_process) <= 0.5, (t_dds, t_in_process)
    assert "0 refused, 0 timeouts" in sim_out, sim_out
    # what the monitor saw: the robot within its limits the whole way, commanded throughout
    robot = tpik.Robot.from_urdf(str(URDF))
    assert len(states) > 1000 and len(commands) > 1000, (len(states), len(commands))
    index = [list(states[0].name).index(n) for n in robot.joint_names]
    q = np.array([[s.position[i] for i in index] for s in states])
    assert (q > robot.lower_limits).all() and (q < robot.upper_limits).all()
    assert max(np.abs(c.data).max() for c in commands) > 0.05
    ticks = [c.clock.sec + c.clock.nanosec * 1e-9 for c in clock]
    assert ticks == sorted(ticks) and ticks[-1] >= t_dds, ticks[-5:]
    assert description and "<robot" in description[0].data
    m = re.search(r"steps (\d+),", node_out)
    assert m and int(m.group(1)) > 1000, node_out


def quaternion_matrix(q):
    return Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()


def test_a_small_rclpy_controller_drives_the_simulated_vehicle_in_ned(tmp_path):
    """A proportional controller that knows nothing of tpik: the arm to a posture, the
    vehicle down 0.5 m and 1 m north of where it starts, from joint states and odometry in
    NED/FRD."""
    robot = tpik.Robot.from_urdf(str(URDF))
    posture = np.array([0.3, 0.8, 0.0, 1.0, 0.0, -0.4, 0.2])
    domain = new_domain()
    peer = Peer(domain, "small_controller")
    got: dict = {"q": None, "odometry": None, "first": None, "objects": []}

    def on_joints(m):
        got["q"] = np.array([m.position[list(m.name).index(n)] for n in robot.joint_names])

    def on_odometry(m):
        got["odometry"] = m
        if got["first"] is None:
            p = m.pose.pose.position
            got["first"] = np.array([p.x, p.y, p.z])

    peer.node.create_subscription(JointState, "joint_states", on_joints, SENSOR)
    peer.node.create_subscription(Odometry, "odometry", on_odometry, SENSOR)
    peer.node.create_subscription(PoseStamped, "object_pose", got["objects"].append, SENSOR)
    # commands are reliable (a best-effort publisher would match no one: standard DDS)
    joints_out = peer.publisher(Float64MultiArray, "joint_velocity_commands", RELIABLE)
    vehicle_out = peer.publisher(TwistStamped, "vehicle_velocity_command", RELIABLE)

    def control():
        if got["q"] is None or got["odometry"] is None:
            return
        qdot = np.clip(1.0 * (posture - got["q"]), -0.3, 0.3)
        joints_out.publish(Float64MultiArray(data=qdot.tolist()))
        o = got["odometry"]
        p = o.pose.pose.position
        goal = got["first"] + [1.0, 0.0, 0.5]  # north and down, in NED
        error_world = goal - np.array([p.x, p.y, p.z])
        v_body = quaternion_matrix(o.pose.pose.orientation).T @ error_world
        t = TwistStamped()
        t.header.stamp = o.header.stamp
        t.header.frame_id = o.child_frame_id
        t.twist.linear.x, t.twist.linear.y, t.twist.linear.z = np.clip(0.4 * v_body, -0.3, 0.3)
        vehicle_out.publish(t)

    peer.node.create_timer(0.01, control)
    log = tmp_path / "sim.log"
    sim = start(
        binary("tpik") + ["--ros2", "--domain-id", str(domain), "--frames", "ned",
                          "--world-frame", "world_ned", "--duration", "12", "--no-log",
                          "--no-plots", "--out", str(tmp_path)],
        log,
    )  # fmt: skip
    try:
        peer.wait("the run's end", lambda: sim.poll() is not None, bound=3 * HANG)
    finally:
        out = stop(sim, log)
        peer.close()
    # it ran (12 s cannot grasp: exit 1, "result: FAILED"), taking this controller's commands
    assert sim.returncode == 1 and "result: FAILED" in out, out
    m = re.search(r"ROS 2 commands:\s+(\d+) joint, (\d+) vehicle taken; 0 refused", out)
    assert m and int(m.group(1)) > 500 and int(m.group(2)) > 500, out
    # the arm went to the posture, the vehicle north and down (NED: x north, z down)
    assert np.abs(got["q"] - posture).max() < 0.05, got["q"] - posture
    p = got["odometry"].pose.pose.position
    moved = np.array([p.x, p.y, p.z]) - got["first"]
    assert moved[0] > 0.7 and moved[2] > 0.35 and abs(moved[1]) < 0.2, moved
    assert got["odometry"].header.frame_id == "world_ned"
    assert got["odometry"].child_frame_id == "vehicle"
    # the vehicle starts 3 m above the seafloor in ENU: z = -3 m in NED
    assert got["first"][2] < -2.5, got["first"]
    # the object's pose in NED, stamped with its image's time (2 Hz, 0.1 s latency)
    o = got["objects"]
    assert len(o) >= 20 and o[0].header.frame_id == "world_ned"
    stamps = [x.header.stamp.sec + x.header.stamp.nanosec * 1e-9 for x in o]
    assert all(math.isclose(b - a, 0.5, abs_tol=1e-6) for a, b in zip(stamps, stamps[1:]))
    assert abs(o[-1].pose.position.z + 0.15) < 0.1, o[-1].pose.position  # the box, 0.15 m up
