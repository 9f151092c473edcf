"""The simulator's multibody dynamics (rapier) against Pinocchio's, on the shipped URDFs.

`cargo run --example dynamics_export` puts tpik-sim's plant in random states (vehicle pose,
arm configuration, velocities), applies random joint torques and a random wrench on the
vehicle, steps it once and writes the accelerations (the change of the multibody's
generalized velocity over the step divided by dt). Pinocchio, an independent
implementation, computes them from the URDF: free-floating forward dynamics (ABA) and
inverse dynamics (RNEA). Water off (density 0: no drag, buoyancy or added mass), gravity on
(9.81 m/s²: the weights of every link through the arm); then the added mass alone (at rest,
no gravity) against Pinocchio's mass matrix plus the added mass's.

Conventions: Pinocchio's free flyer has q = [p, quaternion xyzw], v = [body-frame linear
velocity of the root frame's origin, body-frame angular velocity], and its acceleration is
the time derivative of v; the example writes the vehicle's acceleration that way. Joints
are matched by name (continuous ones take (cos, sin) in q). Pinocchio merges links fixed to
their parents into one body as the simulator does.

What the integrator explains: rapier's step is semi-implicit (its Coriolis and gyroscopic
terms enter the matrix it inverts as M + dt ∂(C v)/∂v), so its acceleration differs from
the continuous-time one by a relative O(dt ω), ω bounding the links' angular velocities
(the vehicle's plus every joint's rate, up to about 1 rad/s here): about 1e-4 at
dt = 1e-4 s. That deviation is first order in dt: at dt = 1e-5 it is ten times smaller,
and the extrapolation to dt → 0 of the two, (10 u̇(1e-5) − u̇(1e-4)) / 9, leaves the
second-order term (dt₁ dt₂ ‖M⁻¹ ∂(Cv)/∂v‖² ≈ 1e-9). At rest (`added`) the step is exact to
rounding. The first state of each export is the plant's first step (rapier computes a
body's mass properties from its colliders at its first step unless told to before).
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from rust_examples import example

ROOT = Path(__file__).resolve().parents[2]
STATES = 40
DT = (1e-4, 1e-5)

# the semi-implicit step's relative deviation, per state: dt ‖M⁻¹ ∂(Cv)/∂v‖, the Coriolis
# terms' 2 ω× at most: ≤ 2 dt × (a bound on every link's angular velocity, rad/s; measured
# up to 1.2); rapier's default joint damping (0.1 N m s/rad) shows as 0.6 of the
# accelerations, a root turning about its origin instead of its centre of mass (offset_com)
# as 1.3e-3
RATE_FACTOR = 2.0
# extrapolated to dt → 0: the second-order term, ≈ 1e-9 (measured 1.3e-9 at most)
EXTRAPOLATED_TOLERANCE = 1e-8
# at rest the step is exact: rounding through mass matrices of condition number ~1e4
# (measured 4e-14)
ADDED_TOLERANCE = 1e-11


def export(urdf: Path, mode: str, seed: int, out: Path, dt: float = DT[0]) -> dict:
    subprocess.run(
        example("dynamics_export") + [str(urdf), mode, str(STATES), str(seed), str(out), repr(dt)],
        cwd=ROOT,
        check=True,
    )
    return json.loads(out.read_text())


def offset_com_urdf(tmp: Path) -> Path:
    """trident.urdf with the vehicle's centre of mass 5 cm off its origin on every axis (a
    free multibody root in rapier turns about its origin: the simulator puts the vehicle's
    rapier frame at its centre of mass)."""
    text = (ROOT / "urdf" / "trident.urdf").read_text()
    vehicle = text.index('<link name="vehicle">')
    origin = text.index('<origin xyz="0 0 0" rpy="0 0 0"/>', vehicle)
    text = text[:origin] + '<origin xyz="0.05 -0.04 0.06" rpy="0 0 0"/>' + text[origin + 33 :]
    path = tmp / "trident_offset_com.urdf"
    path.write_text(text)
    return path


def model_of(urdf: Path, gravity: float):
    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    model.gravity.linear = np.array([0.0, 0.0, -gravity])
    return model


def pin_state(model, joints, s):
    """Pinocchio's q, v and joint torques of one exported state."""
    q = np.zeros(model.nq)
    v = np.zeros(model.nv)
    tau = np.zeros(model.nv)
    q[0:3] = s["position"]
    q[3:7] = s["quaternion_xyzw"]
    v[0:6] = s["vehicle_velocity"]
    for i, name in enumerate(joints):
        j = model.joints[model.getJointId(name)]
        if j.nq == 2:  # continuous: (cos, sin)
            q[j.idx_q : j.idx_q + 2] = [np.cos(s["q"][i]), np.sin(s["q"][i])]
        else:
            q[j.idx_q] = s["q"][i]
        v[j.idx_v] = s["qdot"][i]
        tau[j.idx_v] = s["torques"][i]
    return q, v, tau


def pin_acceleration(model, joints, s):
    """The exported acceleration in Pinocchio's layout."""
    a = np.zeros(model.nv)
    a[0:6] = s["vehicle_acceleration"]
    for i, name in enumerate(joints):
        a[model.joints[model.getJointId(name)].idx_v] = s["qddot"][i]
    return a


def external(model, wrench):
    """The wrench on the vehicle (its frame, about its origin) as Pinocchio's fext."""
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    fext[1] = pin.Force(np.array(wrench[:3]), np.array(wrench[3:]))
    return fext


MODELS = ["trident.urdf", "g500_eca4.urdf", "trident_dual.urdf", "offset_com"]


@pytest.fixture(scope="module")
def rigid(tmp_path_factory):
    """Per model: its URDF and the same states exported at both steps."""
    tmp = tmp_path_factory.mktemp("dynamics")
    out = {}
    for seed, name in enumerate(MODELS):
        urdf = offset_com_urdf(tmp) if name == "offset_com" else ROOT / "urdf" / name
        out[name] = (
            urdf,
            [export(urdf, "rigid", seed, tmp / f"{name}_{dt}.json", dt) for dt in DT],
        )
    return out


def compared(urdf, data):
    """Per state: (sim's acceleration, ABA's, Pinocchio's q, v, τ, fext, largest rate)."""
    model = model_of(urdf, data["gravity"])
    pdata = model.createData()
    assert len(data["states"]) == STATES
    out = []
    for s in data["states"]:
        assert s["wrench_scale"] == 1.0
        q, v, tau = pin_state(model, data["joints"], s)
        fext = external(model, s["wrench"])
        expected = pin.aba(model, pdata, q, v, tau, fext).copy()
        got = pin_acceleration(model, data["joints"], s)
        # a bound on every link's angular velocity: the vehicle's plus every joint's rate
        rate = np.linalg.norm(v[3:6]) + np.sum(np.abs(v[6:]))
        out.append((got, expected, q, v, tau, fext, rate))
    return model, pdata, out


def relative(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.mark.parametrize("name", MODELS)
def test_forward_dynamics_equal_pinocchio_aba_within_the_step(rigid, name):
    urdf, (data, _) = rigid[name]
    _, _, states = compared(urdf, data)
    worst, largest = 0.0, 0.0
    for k, (got, expected, _, _, _, _, rate) in enumerate(states):
        error = relative(got, expected)
        worst = max(worst, error / (data["dt"] * rate))
        largest = max(largest, error)
        assert error < RATE_FACTOR * data["dt"] * rate, (
            f"{name} state {k}: relative error {error:.2e}\nsim {got}\npin {expected}"
        )
    print(f"{name}: {STATES} states, relative error up to {largest:.1e} = {worst:.2f} dt × rate")


@pytest.mark.parametrize("name", MODELS)
def test_the_difference_is_the_steps_and_vanishes_with_it(rigid, name):
    """Ten times smaller at a ten times smaller step; extrapolated to dt → 0, equal."""
    urdf, (coarse, fine) = rigid[name]
    _, _, a = compared(urdf, coarse)
    model, pdata, b = compared(urdf, fine)
    worst = 0.0
    for k, (s1, s2) in enumerate(zip(a, b)):
        e1, e2 = relative(s1[0], s1[1]), relative(s2[0], s2[1])
        assert abs(e1 / e2 - DT[0] / DT[1]) < 0.05 * DT[0] / DT[1], f"{name} state {k}: {e1}, {e2}"
        ratio = DT[0] / DT[1]
        extrapolated = (ratio * s2[0] - s1[0]) / (ratio - 1.0)
        error = relative(extrapolated, s1[1])
        worst = max(worst, error)
        assert error < EXTRAPOLATED_TOLERANCE, f"{name} state {k}: {error:.2e}"
        # and inverse dynamics: RNEA of those accelerations gives back the torques (and no
        # force on the free root: the wrench is in fext)
        _, _, q, v, tau, fext, _ = s1
        needed = pin.rnea(model, pdata, q, v, extrapolated, fext)
        scale = np.max(np.abs(pin.crba(model, pdata, q) @ extrapolated)) + np.max(np.abs(tau))
        assert np.max(np.abs(needed - tau)) < EXTRAPOLATED_TOLERANCE * scale, (
            f"{name} state {k}: RNEA residual {needed - tau}"
        )
    print(f"{name}: extrapolated to dt → 0, largest relative error {worst:.2e}")


def added_mass_matrix(model, pdata, q, bodies):
    """Σ J_Bᵀ M_A J_B over the bodies: J_B the Jacobian of the body's centre of buoyancy
    (its frame's axes), M_A its diagonal added mass there."""
    pin.computeJointJacobians(model, pdata, q)
    pin.updateFramePlacements(model, pdata)
    total = np.zeros((model.nv, model.nv))
    for b in bodies:
        frame = model.getFrameId(b["name"], pin.FrameType.BODY)
        j = pin.getFrameJacobian(model, pdata, frame, pin.ReferenceFrame.LOCAL)
        c = np.array(b["centre_of_buoyancy"])
        cross = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
        jb = np.vstack([j[:3] - cross @ j[3:], j[3:]])
        total += jb.T @ np.diag(b["added_mass"]) @ jb
    return total


@pytest.mark.parametrize("name", ["trident.urdf", "g500_eca4.urdf", "trident_dual.urdf"])
def test_added_mass_accelerates_every_body_per_axis(tmp_path, name):
    """At rest, in water without gravity: (M + Σ J_Bᵀ M_A J_B) u̇ = τ, every body's added
    mass on its own axes (the arm's cylinders have none along their axis)."""
    urdf = ROOT / "urdf" / name
    data = export(urdf, "added", 7, tmp_path / "added.json")
    model = model_of(urdf, 0.0)
    pdata = model.createData()
    anisotropic = [b for b in data["bodies"] if np.ptp(b["added_mass"][:3]) > 0.1]
    assert len(anisotropic) >= 4, "the arm's links have per-axis added mass"
    worst = 0.0
    for k, s in enumerate(data["states"]):
        q, v, tau = pin_state(model, data["joints"], s)
        assert not v.any()
        mass = pin.crba(model, pdata, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        total = mass + added_mass_matrix(model, pdata, q, data["bodies"])
        j = pin.getFrameJacobian(
            model, pdata, model.getFrameId("vehicle", pin.FrameType.BODY), pin.LOCAL
        )
        expected = np.linalg.solve(total, tau + j.T @ np.array(s["wrench"]))
        got = pin_acceleration(model, data["joints"], s)
        error = np.max(np.abs(got - expected)) / np.max(np.abs(expected))
        worst = max(worst, error)
        assert error < ADDED_TOLERANCE, f"{name} state {k}: {error:.2e}\n{got}\n{expected}"
    print(f"{name}: added mass, {STATES} states at rest, largest relative error {worst:.2e}")


# --- the step's first-order term: rapier's integration matrix against Pinocchio's ---------
#
# rapier's step solves (M + dt K̃) Δu = dt (f − b(q, u)) in its own coordinates u (the root's
# world velocity at its centre of mass and world angular velocity, then the joints' rates),
# K̃ its linearization of the bias forces b (Coriolis, centrifugal, gyroscopic) from the
# Jacobians' time derivatives and every link's gyroscopic derivative: the matrix the patch's
# `add_link_mass` assembles (`acc_augmented_mass`). The step's deviation from the continuous
# dynamics is first order in dt and is K̃'s: Δu/dt − M⁻¹(f − b) ≈ −dt M⁻¹ K̃ M⁻¹(f − b). Its
# reference is the same deviation with the exact linearization K = ∂b/∂u, built from
# Pinocchio's RNEA (b is quadratic in u, so central differences give K to rounding).
#
# rapier's K̃ is its own approximation of K (the J̇ terms of rapier's recursion), so the two
# deviations are not equal; measured on 40 states per model at dt = 1e-3: the least-squares
# factor between them 1.04 (trident), 0.96 (g500), 1.06 (trident_dual), the median relative
# difference 0.10, 0.18 and 0.10, the difference in the arm's rows (the vehicle's within
# 1.3 % of the term on the trident). The export's states are the seed's (rapier is
# deterministic), so the bounds below are the measured medians with about 40 % of room. The
# patch's Coriolis term removed from the integration matrix, the factor falls to 0.00-0.04;
# its gyroscopic term removed, the medians rise to 0.23, 0.37 and 0.17 (each red).
FIRST_ORDER_DT = 1e-3
FIRST_ORDER_FACTOR = (0.9, 1.1)
FIRST_ORDER_MEDIAN = {"trident.urdf": 0.14, "g500_eca4.urdf": 0.25, "trident_dual.urdf": 0.14}


def skew(c):
    return np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])


def rapier_coordinates(model, data, s, q):
    """S with Pinocchio's v = S u, and Ṡ u (the rate of S along u), at one exported state."""
    n = model.nv
    rotation = pin.Quaternion(np.array(s["quaternion_xyzw"])).toRotationMatrix()
    c = rotation @ np.array(data["root_offset"])
    joints = [model.joints[model.getJointId(name)].idx_v for name in data["joints"]]
    s_matrix = np.zeros((n, n))
    # linear: Rᵀ (v_c − ω × c); angular: Rᵀ ω; joints: their rates
    s_matrix[0:3, 0:3] = rotation.T
    s_matrix[0:3, 3:6] = rotation.T @ skew(c)
    s_matrix[3:6, 3:6] = rotation.T
    for i, dof in zip(joints, data["dofs"]):
        s_matrix[i, dof] = 1.0

    def rate(u):
        # d/dt of Rᵀ(v_c − ω × c) at fixed u: Ṙᵀ = −Rᵀ[ω]×, ċ = ω × c
        v_c, w = u[0:3], u[3:6]
        out = np.zeros(n)
        out[0:3] = -rotation.T @ np.cross(w, v_c - np.cross(w, c)) - rotation.T @ np.cross(
            w, np.cross(w, c)
        )
        return out

    return s_matrix, rate


def bias_forces(model, pdata, q, mass, s_matrix, rate, u0):
    """b(q, u₀) in rapier's coordinates, Sᵀ(M Ṡu + RNEA(q, Su, 0)) (gravity included), and
    ∂b/∂u there (b is quadratic in u: central differences are exact to rounding)."""
    zero = np.zeros(model.nv)

    def bias(u):
        return s_matrix.T @ (mass @ rate(u) + pin.rnea(model, pdata, q, s_matrix @ u, zero))

    h = 1e-3
    k = np.column_stack([(bias(u0 + h * e) - bias(u0 - h * e)) / (2 * h) for e in np.eye(model.nv)])
    return bias(u0), k


def first_order_terms(urdf, data):
    """Per state: the step's deviation from the continuous dynamics (rapier's) and the exact
    linearization's, both in rapier's coordinates."""
    model = model_of(urdf, data["gravity"])
    pdata = model.createData()
    dt = data["dt"]
    out = []
    for s in data["states"]:
        q, v, tau = pin_state(model, data["joints"], s)
        s_matrix, rate = rapier_coordinates(model, data, s, q)
        u0 = np.array(s["generalized_velocity_before"])
        u1 = np.array(s["generalized_velocity_after"])
        assert np.allclose(s_matrix @ u0, v, atol=1e-9), "the coordinates do not match"
        mass = pin.crba(model, pdata, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        b, k = bias_forces(model, pdata, q, mass, s_matrix, rate, u0)
        pin.computeJointJacobians(model, pdata, q)
        jacobian = pin.getJointJacobian(model, pdata, 1, pin.LOCAL)
        rhs = s_matrix.T @ (tau + jacobian.T @ np.array(s["wrench"])) - b
        m_r = s_matrix.T @ mass @ s_matrix
        continuous = np.linalg.solve(m_r, rhs)
        exact = np.linalg.solve(m_r + dt * k, rhs) - continuous
        out.append(((u1 - u0) / dt - continuous, exact))
    return out


@pytest.mark.parametrize("name", list(FIRST_ORDER_MEDIAN))
def test_the_steps_first_order_term_is_the_linearized_bias_forces(tmp_path, name):
    urdf = ROOT / "urdf" / name
    data = export(urdf, "rigid", 3, tmp_path / "first_order.json", FIRST_ORDER_DT)
    terms = [(got, exact) for got, exact in first_order_terms(urdf, data) if exact.any()]
    assert len(terms) >= 25, "states with velocities"
    got = np.concatenate([g for g, _ in terms])
    exact = np.concatenate([e for _, e in terms])
    factor = got @ exact / (exact @ exact)
    differences = [np.linalg.norm(g - e) / np.linalg.norm(e) for g, e in terms]
    median = float(np.median(differences))
    print(f"{name}: factor {factor:.3f}, median relative difference {median:.3f}")
    assert FIRST_ORDER_FACTOR[0] < factor < FIRST_ORDER_FACTOR[1], factor
    assert median < FIRST_ORDER_MEDIAN[name], median
