"""tpik-ros2 against a real ROS 2 (rclpy from its wheels, Fast DDS): an rclpy node feeds it
joint states, odometry and object poses and reads its commands, which must equal
`tpik.Controller.step` on the same inputs to the bit (f64 through CDR), in ENU/FLU and in
NED/FRD; and every bad or stale message must be kept out, counted, and the node recover.

The NED conversions are written again here from their definition in tpik-ros2's frames
module (products with q_C = (0, s, s, 0), q_D = (0, 1, 0, 0)); that the formulas are the
matrices C R D and C R is checked there against nalgebra, and below against scipy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import tpik
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from ros2_peer import LATCHED, RELIABLE, ROOT, Peer, new_domain, stamp_text, start, stop, values
from rust_examples import binary
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import String as Text

URDF = ROOT / "urdf" / "trident.urdf"
STACK = ROOT / "config" / "trident.toml"
S = math.sqrt(0.5)  # correctly rounded: the bits of Rust's FRAC_1_SQRT_2
C = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
D = np.diag([1.0, -1.0, -1.0])


def vehicle_quaternion(x, y, z, w):
    return [-(S * (x + y)), S * (y - x), S * (z - w), -(S * (w + z))]


def world_quaternion(x, y, z, w):
    return [S * (w + z), S * (w - z), S * (y - x), -(S * (x + y))]


def ned_position(p):
    return [p[1], p[0], -p[2]]


def frd(v):
    return [v[0], -v[1], -v[2], v[3], -v[4], -v[5]]


def test_the_conversions_are_the_matrix_products():
    rng = np.random.default_rng(1)
    for _ in range(20):
        r = Rotation.random(random_state=rng)
        q = r.as_quat()  # x, y, z, w
        got = Rotation.from_quat(vehicle_quaternion(*q)).as_matrix()
        assert np.allclose(got, C @ r.as_matrix() @ D, atol=1e-14)
        got = Rotation.from_quat(world_quaternion(*q)).as_matrix()
        assert np.allclose(got, C @ r.as_matrix(), atol=1e-14)


class Inputs:
    """One set of inputs at a stamp, as the test publishes them (in `frames`)."""

    def __init__(self, rng, k, robot, frames):
        self.sec, self.nanosec = 100 + k, 1000 * k + 7
        self.t = self.sec + self.nanosec * 1e-9
        lo, hi = robot.lower_limits, robot.upper_limits
        self.q = lo + (hi - lo) * rng.uniform(0.2, 0.8, len(lo))
        # an I-AUV near the box, tilted a little, facing it more or less; poses in ENU
        yaw = rng.uniform(-1.0, 1.0)
        rv = Rotation.from_euler("xyz", [rng.normal(0, 0.05), rng.normal(0, 0.05), yaw])
        self.p_vehicle = [-2.6 + rng.normal(0, 0.3), 1.5 + rng.normal(0, 0.3), 3.0]
        self.q_vehicle = rv.as_quat()
        self.p_object = [rng.normal(0, 0.1), rng.normal(0, 0.1), 0.15]
        self.q_object = Rotation.from_euler("z", rng.uniform(-1, 1)).as_quat()
        self.twist = list(rng.normal(0, 0.05, 6))
        self.frames = frames
        if frames == "ned":
            # what a NED/FRD robot publishes for the same state (scipy's matrices)
            self.p_vehicle = list(C @ self.p_vehicle)
            self.q_vehicle = Rotation.from_matrix(C @ rv.as_matrix() @ D).as_quat()
            self.p_object = list(C @ self.p_object)
            ro = Rotation.from_quat(self.q_object)
            self.q_object = Rotation.from_matrix(C @ ro.as_matrix()).as_quat()
            self.twist = frd(self.twist)

    def messages(self, names, world, vehicle):
        js = JointState()
        js.header.stamp.sec, js.header.stamp.nanosec = self.sec, self.nanosec
        order = [3, 0, 6, 1, 5, 2, 4]
        js.name = [names[i] for i in order] + ["gripper_finger"]
        js.position = [float(self.q[i]) for i in order] + [0.02]
        od = Odometry()
        od.header.stamp.sec, od.header.stamp.nanosec = self.sec, self.nanosec
        od.header.frame_id, od.child_frame_id = world, vehicle
        p, q = od.pose.pose.position, od.pose.pose.orientation
        p.x, p.y, p.z = map(float, self.p_vehicle)
        q.x, q.y, q.z, q.w = map(float, self.q_vehicle)
        lin, ang = od.twist.twist.linear, od.twist.twist.angular
        lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = map(float, self.twist)
        ob = PoseStamped()
        ob.header.stamp.sec, ob.header.stamp.nanosec = self.sec - 1, self.nanosec
        ob.header.frame_id = world
        p, q = ob.pose.position, ob.pose.orientation
        p.x, p.y, p.z = map(float, self.p_object)
        q.x, q.y, q.z, q.w = map(float, self.q_object)
        return js, od, ob

    def controller_inputs(self):
        """What the node must hand its controller: ENU/FLU, from the published bits."""
        if self.frames == "ned":
            return (
                ned_position(self.p_vehicle),
                vehicle_quaternion(*self.q_vehicle),
                ned_position(self.p_object),
                world_quaternion(*self.q_object),
                frd(self.twist),
            )
        return self.p_vehicle, self.q_vehicle, self.p_object, self.q_object, self.twist


def run_node(tmp_path, frames, extra=()):
    domain = new_domain()
    world = "world_ned" if frames == "ned" else "world"
    command = binary("tpik-ros2") + [
        "--domain-id", str(domain), "--on-joint-states", "--frames", frames,
        "--world-frame", world, "--stack", str(STACK), *extra,
    ]  # fmt: skip
    return domain, world, command


@pytest.mark.parametrize("frames", ["enu", "ned"])
def test_commands_are_the_controllers_step_to_the_bit(tmp_path, frames):
    robot = tpik.Robot.from_urdf(str(URDF))
    reference = tpik.Controller.from_toml(robot, str(STACK))
    domain, world, command = run_node(tmp_path, frames)
    peer = Peer(domain)
    by_description = frames == "ned"
    if by_description:
        # the robot from robot_description, published (latched) before the node starts
        description = peer.publisher(Text, "robot_description", LATCHED)
        description.publish(Text(data=URDF.read_text()))
        command = [c for c in command] + ["--robot-description"]
    else:
        command += ["--urdf", str(URDF)]
    log = tmp_path / "node.log"
    node = start(command, log)
    try:
        pj = peer.publisher(JointState, "joint_states")
        po = peer.publisher(Odometry, "odometry")
        pb = peer.publisher(PoseStamped, "object_pose")
        twists = peer.record(TwistStamped, "vehicle_velocity_command")
        joints = peer.record(Float64MultiArray, "joint_velocity_commands")
        diagnostics = peer.record(DiagnosticArray, "tpik/diagnostics")
        peer.wait(
            "tpik-ros2 on the bus",
            lambda: all(p.get_subscription_count() > 0 for p in (pj, po, pb)) and diagnostics,
        )
        rng = np.random.default_rng(7 if frames == "enu" else 8)
        steps = 40
        expected = []
        for k in range(steps):
            inputs = Inputs(rng, k, robot, frames)
            js, od, ob = inputs.messages(robot.joint_names, world, "vehicle")
            po.publish(od)
            pb.publish(ob)
            peer.spin(0.02)
            pj.publish(js)
            stamp = stamp_text(js.header.stamp)

            def answered(stamp=stamp):
                return any(
                    stamp_text(d.header.stamp) == stamp and values(d.status[0])["reason"] != ""
                    for d in diagnostics
                )

            peer.wait(f"the command answering joint state {stamp}", answered)
            d = next(d for d in diagnostics if stamp_text(d.header.stamp) == stamp)
            v = values(d.status[0])
            assert v["reason"] == "ok", (v, d.status[0].message)
            # the inputs the step used (the odometry and object of this set, here)
            assert v["stamp.odometry"] == stamp, v
            assert v["stamp.object_pose"] == stamp_text(ob.header.stamp), v
            pv, qv, pobj, qobj, twist = inputs.controller_inputs()
            f = lambda a: np.array(a, dtype=float)  # noqa: E731
            y = reference.step(
                f(inputs.q), (f(pv), f(qv)), (f(pobj), f(qobj)), vehicle_velocity=f(twist),
                time=inputs.t,
            )  # fmt: skip
            want_joints = y[:7].tolist()
            want_twist = reference.vehicle_reference.tolist()
            if frames == "ned":
                want_twist = frd(want_twist)
            peer.wait(
                "the twist", lambda s=js.header.stamp: any(t.header.stamp == s for t in twists)
            )
            tw = next(t for t in twists if t.header.stamp == js.header.stamp).twist
            got_twist = [tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y,
                         tw.angular.z]  # fmt: skip
            assert got_twist == want_twist, (k, got_twist, want_twist)
            peer.wait(
                "the joint command",
                lambda w=want_joints: any(j.data.tolist() == w for j in joints),
            )
            assert any(x != 0.0 for x in want_joints)
            expected.append(want_joints)
        # every non-zero joint command is one of those just checked, in order
        assert [j.data.tolist() for j in joints if any(j.data)] == expected
    finally:
        out = stop(node, log)
        peer.close()
    assert f"steps {steps}," in out, out
    assert ("topic robot_description" in out) == by_description, out


def spoil_joints(kind):
    def f(js, od, ob):
        if kind == "nan":
            js.position[0] = float("nan")
        elif kind == "length":
            js.position = js.position[:-2]
        elif kind == "missing":
            i = list(js.name).index("elbow")
            js.name = [n for n in js.name if n != "elbow"]
            js.position = [p for j, p in enumerate(js.position) if j != i]
        elif kind == "unknown":
            js.name, js.position = ["gripper_finger"], [0.0]
        elif kind == "duplicate":
            names = list(js.name)
            names[1] = names[0]
            js.name = names
        elif kind == "backwards":
            js.header.stamp.sec -= 2
        return js, "joint_states"

    return f


def spoil_odometry(kind):
    def f(js, od, ob):
        if kind == "frame":
            od.header.frame_id = "map"
        elif kind == "child":
            od.child_frame_id = "base_link"
        elif kind == "nan":
            od.twist.twist.angular.z = float("nan")
        elif kind == "unit":
            od.pose.pose.orientation.w *= 1.5
        elif kind == "backwards":
            od.header.stamp.sec -= 2
        return od, "odometry"

    return f


def spoil_object(kind):
    def f(js, od, ob):
        if kind == "frame":
            ob.header.frame_id = "camera"
        elif kind == "nan":
            ob.pose.position.y = float("inf")
        elif kind == "unit":
            ob.pose.orientation.x += 0.3
        elif kind == "backwards":
            ob.header.stamp.sec -= 5
        return ob, "object_pose"

    return f


BAD = [
    ("joint_states", "non_finite", spoil_joints("nan")),
    ("joint_states", "length", spoil_joints("length")),
    ("joint_states", "missing_joint", spoil_joints("missing")),
    ("joint_states", "unknown_joints", spoil_joints("unknown")),
    ("joint_states", "duplicate_joint", spoil_joints("duplicate")),
    ("joint_states", "stamp_backwards", spoil_joints("backwards")),
    ("odometry", "wrong_frame", spoil_odometry("frame")),
    ("odometry", "wrong_frame", spoil_odometry("child")),
    ("odometry", "non_finite", spoil_odometry("nan")),
    ("odometry", "not_unit", spoil_odometry("unit")),
    ("odometry", "stamp_backwards", spoil_odometry("backwards")),
    ("object_pose", "wrong_frame", spoil_object("frame")),
    ("object_pose", "non_finite", spoil_object("nan")),
    ("object_pose", "not_unit", spoil_object("unit")),
    ("object_pose", "stamp_backwards", spoil_object("backwards")),
]


def test_bad_and_stale_messages_zero_the_command_are_counted_and_the_node_recovers(tmp_path):
    robot = tpik.Robot.from_urdf(str(URDF))
    domain, world, command = run_node(tmp_path, "enu", ["--urdf", str(URDF)])
    # a short input timeout: staleness in a tenth of a second of silence
    command += ["--input-timeout", "0.2", "--max-object-age", "1.5"]
    peer = Peer(domain)
    log = tmp_path / "node.log"
    node = start(command, log)
    try:
        pub = {
            "joint_states": peer.publisher(JointState, "joint_states"),
            "odometry": peer.publisher(Odometry, "odometry"),
            "object_pose": peer.publisher(PoseStamped, "object_pose"),
        }
        twists = peer.record(TwistStamped, "vehicle_velocity_command")
        joints = peer.record(Float64MultiArray, "joint_velocity_commands")
        diagnostics = peer.record(DiagnosticArray, "tpik/diagnostics", RELIABLE)
        peer.wait(
            "tpik-ros2 on the bus",
            lambda: all(p.get_subscription_count() > 0 for p in pub.values()) and diagnostics,
        )
        rng = np.random.default_rng(3)
        k = 0

        def newest():
            return values(diagnostics[-1].status[0])

        def good_set():
            nonlocal k
            k += 1
            inputs = Inputs(rng, k, robot, "enu")
            js, od, ob = inputs.messages(robot.joint_names, world, "vehicle")
            return js, od, ob

        def publish(js, od, ob):
            pub["odometry"].publish(od)
            pub["object_pose"].publish(ob)
            peer.spin(0.02)
            pub["joint_states"].publish(js)
            stamp = stamp_text(js.header.stamp)
            peer.wait(
                f"a cycle on joint state {stamp}",
                lambda: (
                    stamp_text(diagnostics[-1].header.stamp) == stamp
                    or newest()["reason"] == "refused"
                ),
            )

        def commanding():
            js, od, ob = good_set()
            publish(js, od, ob)
            peer.wait("a command", lambda: newest()["reason"] == "ok")
            peer.wait("a command that moves", lambda: any(joints[-1].data), bound=10)

        commanding()

        def zero():
            t = twists[-1].twist
            moving = (t.linear.x, t.linear.y, t.linear.z, t.angular.y, t.angular.z)
            return not any(joints[-1].data) and not any(moving)

        for topic, fault, spoil in BAD:
            before = int(newest()[f"{topic}.rejected.{fault}"])
            steps = int(newest()["steps"])
            js, od, ob = good_set()
            bad, _ = spoil(js, od, ob)
            if topic == "joint_states":
                pub["odometry"].publish(od)
                pub["object_pose"].publish(ob)
                peer.spin(0.02)
                pub[topic].publish(bad)
            else:
                pub[topic].publish(bad)
                peer.spin(0.02)
                pub["joint_states"].publish(js)
            peer.wait(
                f"{topic} refused for {fault}",
                lambda t=topic, f=fault, n=before + 1: (
                    newest()["reason"] == "refused"
                    and newest()["refused"] == f"{t}.{f}"
                    and int(newest()[f"{t}.rejected.{f}"]) == n
                ),
                bound=10,
                detail=lambda: f": the node says {newest()}",
            )
            d = diagnostics[-1].status[0]
            assert d.level == b"\x02" and d.message.startswith(f"zero: {topic}: "), d
            # no step computed from it, and the commands zero
            assert int(newest()["steps"]) == steps, (topic, fault)
            peer.wait(f"zero commands after {topic} {fault}", zero, bound=10)
            # good inputs again: commanding again
            commanding()
        # silence: stale joint states, then fresh ones
        peer.wait("stale joint states", lambda: newest()["reason"] == "stale_joint_states")
        peer.wait("zero commands when stale", zero, bound=10)
        commanding()
        # the object seen too long ago on the robot's clock
        js, od, ob = good_set()
        ob.header.stamp.sec = js.header.stamp.sec - 2
        publish(js, od, ob)
        peer.wait("the object stale", lambda: newest()["reason"] == "object_stale")
        peer.wait("zero commands when the object is stale", zero, bound=10)
        commanding()
        assert int(newest()["zero.object_stale"]) >= 1
        assert int(newest()["zero.stale"]) >= 1
    finally:
        out = stop(node, log)
        peer.close()
    assert "refused" in out, out
