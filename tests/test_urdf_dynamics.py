"""Truths about the spatial robots of URDFs (motionuq.models.urdf: robot, dynamics, model).

Every check compares against something independent of the code under test: motionuq's
planar closed form for a planar arm written as a URDF, conservation of energy, a URDF
edited by hand, Pinocchio's own frame placements and Jacobians, analytic gravity torques
of a point mass, and central finite differences of the values for every tangent.
"""

from __future__ import annotations

import pickle
import re
import sysconfig
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp
from tests_support import rounding_tolerance

from motionuq.dual import Dual
from motionuq.errors import SimulationError
from motionuq.models.base import JointFeedback
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.models.planar.dynamics import ArmParameters, PlanarArm
from motionuq.models.planar.kinematics import joint_positions
from motionuq.models.planar.model import PlanarSystems
from motionuq.models.urdf.model import UrdfModel, urdf_model
from motionuq.models.urdf.robot import RobotFamily, RobotSpec, UrdfPath, build_robot, parse_path

DATA = Path(__file__).parent / "data" / "urdf"
PLANAR_URDF = DATA / "planar_2link.urdf"
# The planar arm of tests/data/urdf/planar_2link.urdf (its comment lists the same numbers).
LENGTHS = np.array([0.8, 0.6])
MASSES = np.array([2.0, 1.5])
COM = np.array([0.35, 0.25])
INERTIA = np.array([0.09, 0.05])
PLANAR_DAMPING = np.array([0.3, 0.2])
PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_Q0 = np.array([0.1, -0.785, 0.2, -2.356, 0.1, 1.571, 0.785])
# rounding: placing a point through one joint composes a rotation (a sin and a cos, 4 ulps
# each) with a 3x3 rotation and a translation (three-term sums): ~20 operations per joint
# on coordinates up to the chain's reach.
OPERATIONS_PER_JOINT = 20
# rounding: RNEA / CRBA / ABA make a forward pass of motion transforms and a backward pass
# of force transforms, ~30 chained roundings per body in each.
OPERATIONS_PER_BODY = 60


def dynamics_tolerance(model, torque_size: float) -> float:
    """Rounding allowance of a joint torque computed by two of Pinocchio's algorithms
    (or one in two orders) on the Panda: OPERATIONS_PER_BODY per body, on operands up to
    the larger of the largest torque and the robot's weight (the backward pass carries
    forces of that size)."""
    weight = pin.computeTotalMass(model) * 9.81
    return rounding_tolerance(max(torque_size, weight), OPERATIONS_PER_BODY * model.nv)


def robots_dir() -> Path:
    """example-robot-data's robots in the venv (version 6 has no Python module)."""
    prefix = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    return prefix / "share" / "example-robot-data" / "robots"


PANDA_URDF = robots_dir() / "panda_description" / "urdf" / "panda.urdf"


def panda_spec(**changes) -> RobotSpec:
    """The Panda's 7 arm joints, fingers locked, a 1 kg payload 0.1 m beyond the hand."""
    fields = dict(
        urdf=PANDA_URDF,
        joints=PANDA_JOINTS,
        locked={"panda_finger_joint1": 0.01, "panda_finger_joint2": 0.01},
        end_effector_frame="panda_hand",
        end_effector_offset=[0.0, 0.0, 0.1],
        payload_mass=1.0,
        payload_com=[0.0, 0.02, 0.1],
        payload_frame="panda_hand",
        joint_damping=np.linspace(0.1, 0.4, 7),
        collision=(
            ("panda_link3", np.array([0.0, 0.0, -0.1]), 0.08),
            ("panda_link5", np.array([0.0, 0.08, -0.13]), 0.06),
            ("panda_hand", np.array([0.0, 0.0, 0.05]), 0.05),
            ("panda_link0", np.array([0.0, 0.0, 0.05]), 0.1),
        ),
    )
    fields.update(changes)
    return RobotSpec(**fields)


def planar_spec(payload_mass: float = 0.7) -> RobotSpec:
    return RobotSpec(
        urdf=PLANAR_URDF,
        joints=("shoulder", "elbow"),
        end_effector_frame="tip",
        payload_mass=payload_mass,
        payload_frame="tip",
        joint_damping=PLANAR_DAMPING,
        collision=(
            ("upper", np.zeros(3), 0.1),
            ("fore", np.zeros(3), 0.1),
            ("tip", np.zeros(3), 0.05),
        ),
    )


def planar_arm(payloads: np.ndarray) -> PlanarArm:
    return PlanarArm(
        ArmParameters.broadcast(
            len(payloads),
            LENGTHS,
            MASSES,
            com=COM,
            inertia=INERTIA,
            payload=payloads,
            gravity=9.81,
            damping=PLANAR_DAMPING,
        )
    )


@pytest.fixture(scope="module")
def planar_model() -> UrdfModel:
    return UrdfModel.from_spec(planar_spec(), [0.3, -0.4], uncertain_paths=("payload.mass",))


@pytest.fixture(scope="module")
def panda_model() -> UrdfModel:
    return UrdfModel.from_spec(
        panda_spec(),
        PANDA_Q0,
        uncertain_paths=("payload.mass", "links.panda_link5.mass", "joint_damping.3", "qd0.1"),
    )


@pytest.fixture(scope="module")
def panda_systems(panda_model):
    theta = np.array([[0.5, 3.0, 0.2, 0.1], [1.5, 2.0, 0.05, -0.2]])
    return panda_model.systems(theta)


# ---------------------------------------------------------------------------- the planar arm


def test_planar_urdf_forward_and_inverse_dynamics_equal_the_planar_closed_form(planar_model):
    rng = np.random.default_rng(0)
    payloads = np.array([0.0, 0.7, 2.5])  # payload.mass samples: none, nominal, heavy
    systems = planar_model.systems(payloads[:, None])
    arm = planar_arm(payloads)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, (3, 2))
        qd = rng.uniform(-3.0, 3.0, (3, 2))
        tau = rng.uniform(-10.0, 10.0, (3, 2))
        x = np.concatenate([q, qd], axis=1)
        # Two exact formulations of one mechanics: they differ by rounding only, a few
        # ulps of accelerations of order 10 rad/s^2 (1e-10 leaves a wide margin).
        np.testing.assert_allclose(
            systems.state_derivative(x, tau), arm.state_derivative(x, tau), rtol=1e-10, atol=1e-10
        )
        qdd = rng.uniform(-5.0, 5.0, (3, 2))
        np.testing.assert_allclose(
            systems.inverse_dynamics(q, qd, qdd),
            arm.inverse_dynamics(q, qd, qdd),
            rtol=1e-10,
            atol=1e-10,
        )


def test_planar_urdf_geometry_is_the_planar_one_in_the_xz_plane(planar_model):
    rng = np.random.default_rng(1)
    systems = planar_model.nominal()
    q = rng.uniform(-np.pi, np.pi, (1, 4, 2))
    planar = joint_positions(q, LENGTHS)  # (1, 4, 3, 2): base, elbow, tip
    points = systems.points(q)
    tip = systems.tip(q)
    # The spheres sit at the origins of "upper" (the shoulder), "fore" (the elbow) and
    # "tip": the planar joint positions, planar y being z. rounding: two joints and the
    # tip's offset on coordinates up to the reach, both sides.
    atol = rounding_tolerance(np.sum(LENGTHS), 2 * 3 * OPERATIONS_PER_JOINT)
    np.testing.assert_allclose(points[..., 1], 0.0, rtol=0, atol=atol)  # the plane y = 0
    np.testing.assert_allclose(points[..., [0, 2]], planar, rtol=0, atol=atol)
    np.testing.assert_allclose(tip[..., [0, 2]], planar[..., -1, :], rtol=0, atol=atol)
    # identity: q[0] (4, 2) and q (1, 4, 2) both enter Chain.locate as the same (4, 2)
    # batch (it reshapes before any arithmetic), on the same robot.
    np.testing.assert_array_equal(planar_model.tip_at(q[0]), tip[0])  # identity, above
    # rounding: a sum of two norms of the URDF's translations (a square root each).
    assert planar_model.reach == pytest.approx(np.sum(LENGTHS), rel=rounding_tolerance(1.0, 8))


def test_planar_urdf_motion_with_tangents_equals_the_planar_kind(planar_model):
    """The planar kind's numbers: the same fixed steps of the same dynamics, values and
    forward sensitivities, open and closed loop."""
    rng = np.random.default_rng(2)
    payloads = np.array([0.2, 1.4])
    systems = planar_model.systems(payloads[:, None])
    x0 = systems.x0
    planar = PlanarSystems(planar_arm(payloads), x0)
    integrator = FixedStepIntegrator(np.linspace(0.0, 0.5, 6), None, "rk4", max_step=0.01)
    torque = np.empty((integrator.n_steps, 4, 2, 4))
    torque[..., 0] = np.array([25.0, 6.0]) * np.cos(3 * integrator.stage_times)[..., None]
    torque[..., 1:] = rng.normal(size=(integrator.n_steps, 4, 2, 3))
    for feedback in (None, JointFeedback(kp=np.array([40.0, 20.0]), kd=np.array([4.0, 2.0]))):
        ours = systems.motion(integrator, torque, feedback)
        theirs = planar.motion(integrator, torque, feedback)
        # Rounding of two formulations through 50 steps: states of order 1 rad and tangents
        # of order 1 agree to ~1e-12; 1e-9 leaves room for the error growth of a swing.
        pairs = [
            (ours.states.value, theirs.states.value),
            (ours.states.tangent, theirs.states.tangent),
            (ours.tip.value[..., [0, 2]], theirs.tip.value),
            (ours.tip.tangent[..., [0, 2], :], theirs.tip.tangent),
            (ours.points.value[..., [0, 2]], theirs.points.value),
            (ours.points.tangent[..., [0, 2], :], theirs.points.tangent),
        ]
        for got, expected in pairs:
            np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)


# ---------------------------------------------------------------------------- the Panda


def test_panda_conserves_energy_without_torque_and_damping():
    model = UrdfModel.from_spec(panda_spec(joint_damping=np.zeros(7)), PANDA_Q0)
    systems = model.nominal()
    pin_model, data = systems.models[0], systems.datas[0]
    n = 7

    def rhs(t, y):
        return systems.state_derivative(y[None], np.zeros(n))[0]

    y0 = np.concatenate([PANDA_Q0, np.full(n, 0.5)])
    times = np.linspace(0.0, 2.0, 41)
    solution = solve_ivp(rhs, (0.0, 2.0), y0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=times)
    assert solution.status == 0
    kinetic = np.array(
        [pin.computeKineticEnergy(pin_model, data, y[:n], y[n:]) for y in solution.y.T]
    )
    potential = np.array([pin.computePotentialEnergy(pin_model, data, y[:n]) for y in solution.y.T])
    energy = kinetic + potential
    # The energy exchanged (the largest kinetic energy) scales the drift: DOP853 at
    # tolerances 1e-12 keeps it near 1e-11 of that over 2 s of falling; 1e-8 is the
    # brief's bound, and a wrong right-hand side (a dropped Coriolis term, a sign) drifts
    # by order one.
    assert kinetic.max() > 1.0  # the arm did fall and swing
    drift = np.max(np.abs(energy - energy[0])) / kinetic.max()
    assert drift < 1e-8


def test_link_inertias_of_the_urdf_add_up_to_pinocchios_joint_bodies():
    robot = build_robot(panda_spec(payload_mass=0.0))
    for joint in range(1, 8):
        total = sum(p for j, p in robot.link_parameters.values() if j == joint)
        # rounding: the parser's sum and ours of each link's inertia moved into the joint's
        # frame (a rotation R I R^T and the parallel-axis term: ~50 operations) on
        # dynamic parameters up to the body's largest (its mass) -> rounding_tolerance.
        expected = robot.body_parameters[joint - 1]
        np.testing.assert_allclose(
            total, expected, rtol=0, atol=rounding_tolerance(np.abs(expected).max(), 50)
        )


def test_link_mass_sample_equals_a_urdf_with_that_link_edited(panda_model, tmp_path):
    """links.NAME.mass scales the link's mass and rotational inertia, its com fixed."""
    scale = 1.8
    tree = ET.parse(PANDA_URDF)
    for link in tree.getroot().iter("link"):
        if link.get("name") == "panda_link5":
            inertial = link.find("inertial")
            mass = inertial.find("mass")
            mass.set("value", repr(float(mass.get("value")) * scale))
            tensor = inertial.find("inertia")
            for key, value in tensor.attrib.items():
                tensor.set(key, repr(float(value) * scale))
    edited = tmp_path / "panda_heavy_link5.urdf"
    tree.write(edited)
    reference = build_robot(panda_spec(urdf=edited)).model
    nominal_mass = panda_model.robot.link_masses["panda_link5"]
    theta = np.array([[1.0, scale * nominal_mass, 0.25, 0.0]])
    ours = panda_model.systems(theta).models[0]
    rng = np.random.default_rng(3)
    q, v, a = rng.uniform(-1, 1, (3, 7))
    # The same parameters reached by two routes (scaled dynamic parameters vs the parser's
    # own sums): agreement to rounding of torques of order 10 N m.
    np.testing.assert_allclose(
        pin.rnea(ours, ours.createData(), q, v, a),
        pin.rnea(reference, reference.createData(), q, v, a),
        rtol=1e-12,
        atol=1e-12,
    )
    np.testing.assert_allclose(
        pin.crba(ours, ours.createData(), q),
        pin.crba(reference, reference.createData(), q),
        rtol=1e-12,
        atol=1e-13,
    )


def test_payload_mass_adds_the_gravity_torque_of_a_point_mass(panda_model):
    """tau_g(m) - tau_g(0) = -m J_c^T g at rest, J_c the Jacobian of the payload's centre of
    mass taken from Pinocchio's frame Jacobian with the offset term."""
    masses = np.array([0.0, 0.8, 2.3])
    theta = np.column_stack([masses, np.full(3, 2.0), np.full(3, 0.2), np.zeros(3)])
    systems = panda_model.systems(theta)
    rng = np.random.default_rng(4)
    q = np.tile(rng.uniform(-1, 1, 7), (3, 1))
    zero = np.zeros((3, 7))
    tau = systems.inverse_dynamics(q, zero, zero)
    model = panda_model.robot.model
    data = model.createData()
    frame = model.getFrameId("panda_hand")
    pin.computeJointJacobians(model, data, q[0])
    pin.updateFramePlacements(model, data)
    jac = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    lever = data.oMf[frame].rotation @ np.array([0.0, 0.02, 0.1])
    jac_com = jac[:3] - pin.skew(lever) @ jac[3:]
    gravity = np.array([0.0, 0.0, -9.81])
    expected = -np.outer(masses - masses[0], jac_com.T @ gravity)
    # Gravity torques of order 10 N m through two exact routes: rounding only.
    np.testing.assert_allclose(tau - tau[0], expected, rtol=1e-10, atol=1e-10)
    assert np.abs(expected).max() > 1.0  # the payload matters at this pose


def test_payload_with_inertia_equals_a_link_welded_to_its_frame(tmp_path):
    """A payload (mass, com, 3x3 inertia in the payload frame's axes) is the rigid body a
    URDF link welded to that frame at com would be; panda_hand is turned against joint 7,
    so the inertia's rotation into the joint frame is exercised."""
    mass, com = 1.3, np.array([0.01, -0.02, 0.12])
    inertia = np.array([[0.02, 0.003, -0.001], [0.003, 0.015, 0.002], [-0.001, 0.002, 0.01]])
    tree = ET.parse(PANDA_URDF)
    root = tree.getroot()
    link = ET.SubElement(root, "link", name="payload_body")
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(mass))
    keys = {
        "ixx": (0, 0),
        "ixy": (0, 1),
        "ixz": (0, 2),
        "iyy": (1, 1),
        "iyz": (1, 2),
        "izz": (2, 2),
    }
    ET.SubElement(
        inertial, "inertia", **{k: repr(float(inertia[i, j])) for k, (i, j) in keys.items()}
    )
    joint = ET.SubElement(root, "joint", name="payload_weld", type="fixed")
    ET.SubElement(joint, "parent", link="panda_hand")
    ET.SubElement(joint, "child", link="payload_body")
    ET.SubElement(joint, "origin", xyz=" ".join(repr(float(c)) for c in com), rpy="0 0 0")
    welded = tmp_path / "panda_with_payload.urdf"
    tree.write(welded)
    reference = build_robot(panda_spec(urdf=welded, payload_frame=None)).model
    ours = build_robot(
        panda_spec(payload_mass=mass, payload_com=com, payload_inertia=inertia)
    ).model
    rng = np.random.default_rng(11)
    q, v, a = rng.uniform(-1, 1, (3, 7))
    # The same body through the URDF parser and through dynamic parameters: rounding.
    np.testing.assert_allclose(
        pin.rnea(ours, ours.createData(), q, v, a),
        pin.rnea(reference, reference.createData(), q, v, a),
        rtol=1e-12,
        atol=1e-12,
    )
    np.testing.assert_allclose(
        pin.crba(ours, ours.createData(), q),
        pin.crba(reference, reference.createData(), q),
        rtol=1e-12,
        atol=1e-13,
    )


def test_geometry_matches_pinocchio_frames_and_frame_jacobians(panda_model):
    robot = panda_model.robot
    model, data = robot.model, robot.model.createData()
    systems = panda_model.nominal()
    rng = np.random.default_rng(5)
    q = rng.uniform(-2, 2, (1, 3, 7))
    dq = rng.normal(size=(1, 3, 7, 2))
    points, tip = systems.geometry_dual(Dual(q, dq))
    spec = robot.spec
    anchors = [(f, c) for f, c, _ in spec.collision] + [
        (spec.end_effector_frame, spec.end_effector_offset)
    ]
    for k in range(3):
        pin.computeJointJacobians(model, data, q[0, k])
        pin.updateFramePlacements(model, data)
        for p, (frame_name, centre) in enumerate(anchors):
            frame = model.getFrameId(frame_name)
            position = data.oMf[frame].act(centre)
            jac = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            jac_point = jac[:3] - pin.skew(data.oMf[frame].rotation @ centre) @ jac[3:]
            got = tip if p == len(spec.collision) else points[..., p, :]
            # Positions of order 1 m composed along 7 joints: rounding only, on coordinates
            # up to the reach, both sides.
            np.testing.assert_allclose(
                got.value[0, k], position, rtol=0,
                atol=rounding_tolerance(panda_model.reach, 2 * 8 * OPERATIONS_PER_JOINT),
            )
            np.testing.assert_allclose(
                got.tangent[0, k], jac_point @ dq[0, k], rtol=1e-12, atol=1e-13
            )
    # identity: Chain.locate and Chain.locate_dual place the points by the same _poses and
    # _points on the same q; the tangents are the only other work locate_dual does.
    np.testing.assert_allclose(systems.points(q), points.value, rtol=0, atol=0)
    np.testing.assert_allclose(systems.tip(q), tip.value, rtol=0, atol=0)


def test_motion_tangents_equal_central_differences(panda_systems):
    rng = np.random.default_rng(6)
    systems = panda_systems
    integrator = FixedStepIntegrator(np.linspace(0.0, 0.25, 6), None, "rk4", max_step=0.0125)
    rest = np.zeros((2, 7))
    hold = systems.inverse_dynamics(systems.x0[:, :7], rest, rest)[0]
    n_dir = 3
    torque = np.empty((integrator.n_steps, 4, 7, 1 + n_dir))
    torque[..., 0] = hold + 3.0 * np.sin(9.0 * integrator.stage_times)[..., None]
    torque[..., 1:] = rng.normal(size=(integrator.n_steps, 4, 7, n_dir))
    h = 1e-4
    for feedback in (None, JointFeedback(kp=np.full(7, 5.0), kd=np.full(7, 0.3))):
        motion = systems.motion(integrator, torque, feedback)
        assert motion.states.value.shape == (2, 6, 14)
        assert motion.states.tangent.shape == (2, 6, 14, n_dir)
        assert motion.points.tangent.shape == (2, 6, 4, 3, n_dir)
        assert motion.tip.tangent.shape == (2, 6, 3, n_dir)
        for d in range(n_dir):
            step = h * torque[..., 1 + d : 2 + d]
            plus = systems.motion(integrator, torque[..., :1] + step, feedback)
            minus = systems.motion(integrator, torque[..., :1] - step, feedback)
            for name in ("states", "points", "tip"):
                fd = (getattr(plus, name).value - getattr(minus, name).value) / (2 * h)
                tangent = getattr(motion, name).tangent[..., d]
                # Central differences of a smooth map: truncation ~h^2 |x'''| ~ 1e-8 of the
                # tangent's scale, rounding ~eps/h ~ 1e-12; measured ~1e-10.
                scale = np.abs(tangent).max()
                np.testing.assert_allclose(tangent, fd, rtol=1e-6, atol=1e-7 * scale)


def test_values_only_motion_equals_the_value_column_of_the_tangent_motion(panda_systems):
    integrator = FixedStepIntegrator(np.linspace(0.0, 0.1, 3), None, "rk45", max_step=0.02)
    torque = np.random.default_rng(7).normal(size=(integrator.n_steps, 7, 7, 3))
    with_tangents = panda_systems.motion(integrator, torque)
    alone = panda_systems.motion(integrator, torque[..., :1])
    assert alone.states.tangent is None and alone.points.tangent is None
    # The same arithmetic (ABA from the derivatives call vs pin.aba): rounding only.
    np.testing.assert_allclose(
        alone.states.value, with_tangents.states.value, rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(alone.tip.value, with_tangents.tip.value, rtol=1e-12, atol=1e-12)


def test_inverse_dynamics_dual_tangents_equal_central_differences(panda_systems):
    rng = np.random.default_rng(8)
    n_t, n_s, n, n_dir = 3, 2, 7, 4
    q, qd, qdd = (rng.uniform(-1, 1, (n_t, n_s, n)) for _ in range(3))
    dq, dqd, dqdd = (rng.normal(size=(n_t, n_s, n, n_dir)) for _ in range(3))
    tau = panda_systems.inverse_dynamics_dual(Dual(q, dq), Dual(qd, dqd), Dual(qdd, dqdd))
    # The values come from Pinocchio's RNEA derivatives pass, the plain values from
    # pin.rnea: two orders of the same sums (dynamics_tolerance).
    values = panda_systems.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(
        tau.value, values, rtol=0,
        atol=dynamics_tolerance(panda_systems.models[0], np.abs(values).max()),
    )
    h = 1e-5
    for d in range(n_dir):

        def at(sign, d=d):
            return panda_systems.inverse_dynamics(
                q + sign * h * dq[..., d],
                qd + sign * h * dqd[..., d],
                qdd + sign * h * dqdd[..., d],
            )

        fd = (at(1) - at(-1)) / (2 * h)
        # Truncation ~h^2 |tau'''| ~ 1e-9, rounding ~eps |tau| / h ~ 1e-10.
        np.testing.assert_allclose(tau.tangent[..., d], fd, rtol=1e-6, atol=1e-7)
    # Broadcast (zero-stride) inputs, as the inverse formulation passes them, and a
    # missing tangent (zero).
    path = Dual(np.broadcast_to(q[:, :1], q.shape), np.broadcast_to(dq[:, :1], dq.shape))
    partial = panda_systems.inverse_dynamics_dual(path, Dual(qd), Dual(qdd, dqdd))
    full = panda_systems.inverse_dynamics_dual(
        Dual(np.array(path.value), np.array(path.tangent)), Dual(qd, 0 * dqd), Dual(qdd, dqdd)
    )
    # rounding: the same Jacobians times tangents, but a matmul over a zero-stride operand
    # may take another kernel than over a copy: 3 n products summed, on terms up to
    # |J| |dq| (adding the zero tangent's 0 products is exact).
    _, j_q, _, j_qdd = panda_systems.inverse_dynamics_jacobians(np.array(path.value), qd, qdd)
    terms = np.abs(j_q) @ np.abs(path.tangent) + np.abs(j_qdd) @ np.abs(dqdd)
    np.testing.assert_allclose(
        partial.tangent, full.tangent, rtol=0, atol=rounding_tolerance(terms.max(), 3 * n)
    )


def test_inverse_dynamics_jacobians_shapes_and_mass_matrix(panda_systems):
    rng = np.random.default_rng(13)
    q, qd, qdd = (rng.uniform(-1, 1, (3, 2, 7)) for _ in range(3))
    tau, j_q, j_qd, j_qdd = panda_systems.inverse_dynamics_jacobians(q, qd, qdd)
    assert tau.shape == (3, 2, 7) and j_q.shape == j_qd.shape == j_qdd.shape == (3, 2, 7, 7)
    # RNEA and its derivative pass compute tau in different orders: rounding of ~50 N m
    # (dynamics_tolerance).
    values = panda_systems.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(
        tau, values, rtol=0, atol=dynamics_tolerance(panda_systems.models[0], np.abs(values).max())
    )
    for k in range(3):
        for s, model in enumerate(panda_systems.models):
            mass = pin.crba(model, model.createData(), q[k, s])
            mass = np.triu(mass) + np.triu(mass, 1).T  # CRBA fills the upper triangle
            # d tau / d qdd is the mass matrix (CRBA, another algorithm): rounding only, of
            # OPERATIONS_PER_BODY per body on composite inertias up to the largest entry.
            np.testing.assert_allclose(
                j_qdd[k, s], mass, rtol=1e-12,
                atol=rounding_tolerance(np.abs(mass).max(), OPERATIONS_PER_BODY * model.nv),
            )


def test_forward_of_inverse_dynamics_is_the_identity(panda_systems):
    rng = np.random.default_rng(9)
    q, qd, qdd = (rng.uniform(-1, 1, (2, 7)) for _ in range(3))
    tau = panda_systems.inverse_dynamics(q, qd, qdd)
    x = np.concatenate([q, qd], axis=1)
    # ABA undoes RNEA + damping up to rounding amplified by the mass matrix's condition
    # (~1e3 for the Panda): 1e-9 on accelerations of order 1 rad/s^2.
    np.testing.assert_allclose(
        panda_systems.state_derivative(x, tau)[:, 7:], qdd, rtol=1e-9, atol=1e-9
    )


def test_geometry_dual_tangents_equal_central_differences(panda_systems):
    rng = np.random.default_rng(10)
    q = rng.uniform(-2, 2, (2, 5, 7))
    dq = rng.normal(size=(2, 5, 7, 3))
    points, tip = panda_systems.geometry_dual(Dual(q, dq))
    assert points.value.shape == (2, 5, 4, 3) and points.tangent.shape == (2, 5, 4, 3, 3)
    assert tip.value.shape == (2, 5, 3) and tip.tangent.shape == (2, 5, 3, 3)
    h = 1e-5
    for d in range(3):
        fd_points = (
            panda_systems.points(q + h * dq[..., d]) - panda_systems.points(q - h * dq[..., d])
        ) / (2 * h)
        fd_tip = (panda_systems.tip(q + h * dq[..., d]) - panda_systems.tip(q - h * dq[..., d])) / (
            2 * h
        )
        # Truncation ~h^2 |x'''| ~ 1e-10 m, rounding ~eps / h ~ 1e-11.
        np.testing.assert_allclose(points.tangent[..., d], fd_points, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(tip.tangent[..., d], fd_tip, rtol=1e-7, atol=1e-9)
    # The base sphere (panda_link0) does not move.
    # exact: a point carried by the world (carrier 0) gets W_0 x x - T_0 with W_0 = T_0 = 0,
    # products of zeros with finite values: 0.0 with no rounding.
    np.testing.assert_array_equal(points.tangent[:, :, 3], 0.0)  # exact, above


def _textbook_rhs(systems, kp, rate, n_col):
    """The forward sensitivity system the obvious way (one numpy expression per sample,
    Pinocchio's returned arrays): x (n_s, 2n n_col) flattened from (n_s, 2n, n_col), u (n,
    n_col); the arithmetic `UrdfSystems.motion` must reproduce."""
    n, n_s = systems.n_joints, systems.n_samples

    def rhs(x_flat, u):
        x = x_flat.reshape(n_s, 2 * n, n_col)
        out = np.empty_like(x)
        for s, (model, data) in enumerate(zip(systems.models, systems.datas, strict=True)):
            q, v = x[s, :n, 0].copy(), x[s, n:, 0].copy()
            net = u[:, 0] - rate[s] * v - kp * q
            if n_col == 1:
                acc = pin.aba(model, data, q, v, net)
                out[s, n:, 0] = acc
            else:
                d_q, d_v, minv = (np.array(a) for a in pin.computeABADerivatives(
                    model, data, q, v, net))  # fmt: skip
                out[s, n:, 0] = data.ddq
                jac = np.hstack([d_q - minv * kp, d_v - minv * rate[s]])
                out[s, n:, 1:] = jac @ x[s, :, 1:] + minv @ u[:, 1:]
            out[s, :n] = x[s, n:]
        return out.reshape(n_s, -1)

    return rhs


@pytest.mark.parametrize("method", ["rk4", "rk45", "dop853"])
def test_motion_is_the_integrators_scheme_on_the_textbook_right_hand_side(panda_systems, method):
    """`UrdfSystems.motion` runs its own stage loop (compiled stage sums and slopes reading
    Pinocchio's buffers in place): it must be `FixedStepIntegrator.integrate` of the
    sensitivity system written plainly, to rounding, values and tangents, open and closed
    loop."""
    rng = np.random.default_rng(14)
    systems = panda_systems
    integrator = FixedStepIntegrator(np.linspace(0.0, 0.2, 5), [0.07], method, max_step=0.01)
    n_stages = integrator.tableau.n_stages
    rest = np.zeros((2, 7))
    hold = systems.inverse_dynamics(systems.x0[:, :7], rest, rest)[0]
    torque = np.empty((integrator.n_steps, n_stages, 7, 4))
    torque[..., 0] = hold + 2.0 * np.sin(7.0 * integrator.stage_times)[..., None]
    torque[..., 1:] = rng.normal(size=(integrator.n_steps, n_stages, 7, 3))
    # Gains the wrist's small inertias keep stable at 10 ms steps (|lambda| h < 2.5).
    for feedback in (None, JointFeedback(kp=np.linspace(20, 2, 7), kd=np.linspace(2, 0.2, 7))):
        kp = np.zeros(7) if feedback is None else feedback.kp
        rate = systems.damping if feedback is None else systems.damping + feedback.kd
        for n_col in (1, 4):
            y0 = np.zeros((2, 14, n_col))
            y0[..., 0] = systems.x0
            expected = integrator.integrate(
                _textbook_rhs(systems, kp, rate, n_col), y0.reshape(2, -1), torque[..., :n_col]
            ).reshape(-1, 2, 14, n_col)
            got = systems.motion(integrator, torque[..., :n_col], feedback).states
            np.testing.assert_allclose(
                got.value, np.moveaxis(expected[..., 0], 1, 0), rtol=1e-12, atol=1e-12
            )
            if n_col > 1:
                # Tangents of order 1-10: the two orders of summation differ by rounding.
                np.testing.assert_allclose(
                    got.tangent, np.moveaxis(expected[..., 1:], 1, 0), rtol=1e-10, atol=1e-10
                )


def test_motion_rejects_torques_of_the_wrong_shape(panda_systems):
    integrator = FixedStepIntegrator(np.linspace(0.0, 0.1, 3), None, "rk4", max_step=0.05)
    with pytest.raises(ValueError, match="expected torques"):
        panda_systems.motion(integrator, np.zeros((integrator.n_steps, 3, 7, 1)))
    with pytest.raises(ValueError, match="expected torques"):
        panda_systems.motion(integrator, np.zeros((integrator.n_steps, 4, 6, 1)))


def test_locate_dual_is_the_jacobian_times_the_tangents(panda_systems):
    """`Chain.locate_dual` sums the joints' twists instead of forming the Jacobian: the
    same points bit for bit, the same tangents to rounding."""
    chain = panda_systems.robot.chain
    rng = np.random.default_rng(15)
    q = rng.uniform(-2, 2, (3, 4, 7))
    dq = rng.normal(size=(3, 4, 7, 5))
    located, jac = chain.locate(q, jacobian=True)
    points, tangent = chain.locate_dual(q, dq)
    # identity: both place the points by the same _poses and _points on the same q.
    np.testing.assert_array_equal(points, located)  # identity, above
    expected = np.einsum("...kin,...nd->...kid", jac, dq)
    np.testing.assert_allclose(tangent, expected, rtol=1e-12, atol=1e-13)
    # A non-contiguous dq, as the motion's state tangents slice it.
    states = rng.normal(size=(3, 4, 14, 5))
    _, sliced = chain.locate_dual(q, states[..., :7, :])
    np.testing.assert_allclose(
        sliced, np.einsum("...kin,...nd->...kid", jac, states[..., :7, :]), rtol=1e-12,
        atol=1e-13,
    )  # fmt: skip


def test_inverse_dynamics_at_repeated_and_many_points_is_pinocchios(panda_systems):
    """`_at_points` evaluates each distinct point once, in chunks over its Data pool, and
    copies the results out of Pinocchio's buffers: equal, bit for bit, to one Pinocchio
    call per point, for repeated points and more points than the pool holds."""
    from motionuq.models.urdf.dynamics import POOL_SIZE

    rng = np.random.default_rng(16)
    n_points = POOL_SIZE + 9
    q, qd, qdd = (rng.uniform(-1, 1, (n_points, 2, 7)) for _ in range(3))
    for a in (q, qd, qdd):  # repeated points, in both samples
        a[5] = a[2]
        a[POOL_SIZE + 3] = a[2]
    tau, j_q, j_qd, j_qdd = panda_systems.inverse_dynamics_jacobians(q, qd, qdd)
    values = panda_systems.inverse_dynamics(q, qd, qdd)
    damping = panda_systems.damping
    for s, model in enumerate(panda_systems.models):
        data = model.createData()
        for k in range(n_points):
            d_q, d_v, mass = pin.computeRNEADerivatives(model, data, q[k, s], qd[k, s], qdd[k, s])
            # identity: the same Pinocchio call on the same point (that is the claim: one
            # evaluation per distinct point, copied out), then the same correctly rounded
            # elementwise product and sum for the damping.
            np.testing.assert_array_equal(tau[k, s], data.tau + damping[s] * qd[k, s])
            np.testing.assert_array_equal(j_q[k, s], d_q)  # identity: the same call
            np.testing.assert_array_equal(  # identity, above
                j_qd[k, s], d_v + np.diag(damping[s])
            )  # identity: the same call and elementwise sum
            np.testing.assert_array_equal(j_qdd[k, s], mass)  # identity: the same call
            expected = pin.rnea(model, data, q[k, s], qd[k, s], qdd[k, s])
            # identity: as above, pin.rnea on the same point.
            np.testing.assert_array_equal(values[k, s], expected + damping[s] * qd[k, s])


def test_a_blown_up_sample_raises_simulation_error_naming_it(panda_model):
    systems = panda_model.systems(np.array([[1.0, 2.0, 0.2, 0.0], [1.0, 2.0, 0.2, 1e300]]))
    integrator = FixedStepIntegrator(np.linspace(0.0, 0.1, 3), None, "rk4", max_step=0.05)
    torque = np.zeros((integrator.n_steps, 4, 7, 2))
    for columns in (1, 2):
        with pytest.raises(SimulationError, match="non-finite") as error:
            systems.motion(integrator, torque[..., :columns])
        assert error.value.sample == 1


# ---------------------------------------------------------------------------- model and paths


def test_model_interface_and_limits(panda_model, panda_systems):
    assert panda_model.n_joints == 7 and panda_model.n_dim == 3
    assert panda_systems.n_samples == 2
    # exact: the limits are the URDF's decimal literals, each parsed (correctly rounded)
    # to the same double as the literal here, with no arithmetic.
    np.testing.assert_array_equal(panda_model.effort_limits, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_array_equal(panda_model.velocity_limits, [2.175] * 4 + [2.61] * 3)
    # exact: the URDF's literals, parsed.
    np.testing.assert_array_equal(  # exact, above
        panda_model.lower_position_limits[[1, 3, 5]], [-1.7628, -3.0718, -0.0175]
    )
    # exact: the URDF's literals, parsed.
    np.testing.assert_array_equal(  # exact, above
        panda_model.upper_position_limits[[1, 3, 5]], [1.7628, -0.0698, 3.7525]
    )
    # Joint-to-joint distances of the Panda's URDF (0.316, 0.0825, |(-0.0825, 0.384)|,
    # 0.088) plus the hand (0.107) and the offset (0.1).
    expected = 0.316 + 0.0825 + np.hypot(0.0825, 0.384) + 0.088 + 0.107 + 0.1
    assert panda_model.reach == pytest.approx(expected, rel=1e-12)
    # Samples replace the nominal values at their paths: qd0.1, joint_damping.3.
    # identity: the samples and the nominal values are copied, not computed.
    np.testing.assert_array_equal(panda_systems.x0[:, 8], [0.1, -0.2])  # identity, above
    np.testing.assert_array_equal(panda_systems.x0[:, :7], np.tile(PANDA_Q0, (2, 1)))
    np.testing.assert_array_equal(panda_systems.damping[:, 3], [0.2, 0.05])  # identity: copy
    nominal = panda_model.nominal()
    # identity: panda_spec's damping is this np.linspace, copied into the nominal.
    np.testing.assert_allclose(nominal.damping[0], np.linspace(0.1, 0.4, 7), rtol=0, atol=0)
    q = np.tile(PANDA_Q0, (1, 1))
    # identity: (7,) and (1, 7) enter Chain.locate as the same (1, 7) batch.
    np.testing.assert_allclose(panda_model.tip_at(PANDA_Q0), nominal.tip(q)[0], rtol=0, atol=0)


def test_urdf_model_of_a_problem_has_its_nominal_at_the_means():
    """`urdf_model` reads a problem by attribute (the spec's records); the nominal robot
    has each uncertain parameter at its distribution's mean, as the planar kind's."""
    spec = planar_spec()
    system = SimpleNamespace(
        urdf=str(PLANAR_URDF),
        joints=spec.joints,
        locked=(),
        end_effector=SimpleNamespace(frame="tip", offset=(0.0, 0.0, 0.0)),
        gravity=(0.0, 0.0, -9.81),
        payload=SimpleNamespace(mass=0.7, com=(0.0, 0.0, 0.0), frame="tip", inertia=None),
        joint_damping=tuple(PLANAR_DAMPING),
        collision=tuple(
            SimpleNamespace(frame=f, center=tuple(c), radius=r) for f, c, r in spec.collision
        ),
    )
    parameters = (
        SimpleNamespace(
            path="payload.mass", distribution="uniform", params={"low": 1.0, "high": 2.0}
        ),
        SimpleNamespace(path="q0.1", distribution="normal", params={"mean": -0.5, "std": 0.1}),
    )
    problem = SimpleNamespace(
        system=system,
        task=SimpleNamespace(q0=(0.3, -0.4), qd0=(0.0, 0.0)),
        is_uncertain=True,
        uncertainty=SimpleNamespace(parameters=parameters, paths=("payload.mass", "q0.1")),
    )
    model = urdf_model(problem)
    assert model.uncertain_paths == ("payload.mass", "q0.1")
    # exact: q0.0 is the task's literal, q0.1 the normal's mean, its loc -0.5 (scipy's
    # loc + scale * 0); the rates are the literal zeros. No rounding anywhere.
    np.testing.assert_array_equal(model.q0, [0.3, -0.5])  # exact, above
    nominal = model.nominal()
    np.testing.assert_array_equal(nominal.x0, [[0.3, -0.5, 0.0, 0.0]])  # exact: as q0 above
    x = np.array([[0.2, 0.9, -1.0, 2.0]])
    tau = np.array([3.0, -1.0])
    # The nominal payload is the mean 1.5 kg: the planar closed form with it (rounding).
    np.testing.assert_allclose(
        nominal.state_derivative(x, tau),
        planar_arm(np.array([1.5])).state_derivative(x, tau),
        rtol=1e-10,
        atol=1e-10,
    )
    assert len(model.radii) == 3 and model.n_dim == 3


def test_systems_pickle_without_their_workspaces(panda_systems):
    rng = np.random.default_rng(12)
    q = rng.uniform(-1, 1, (3, 2, 7))
    before = panda_systems.inverse_dynamics(q, q, q)  # makes the Data pool
    loaded = pickle.loads(pickle.dumps(panda_systems))
    x = rng.uniform(-1, 1, (2, 14))
    # identity: a pickle round trip, then the same code on the same inputs.
    np.testing.assert_array_equal(  # identity, above
        loaded.state_derivative(x, 1.0), panda_systems.state_derivative(x, 1.0)
    )
    np.testing.assert_array_equal(loaded.inverse_dynamics(q, q, q), before)  # identity: same


@pytest.mark.parametrize(
    ("path", "parsed"),
    [
        ("payload.mass", UrdfPath("payload_mass")),
        ("payload.com.0", UrdfPath("payload_com", 0)),
        ("payload.com.2", UrdfPath("payload_com", 2)),
        ("links.panda_link5.mass", UrdfPath("link_mass", link="panda_link5")),
        ("links.arm.v2.mass", UrdfPath("link_mass", link="arm.v2")),
        ("joint_damping.3", UrdfPath("joint_damping", 3)),
        ("q0.0", UrdfPath("q0", 0)),
        ("qd0.12", UrdfPath("qd0", 12)),
    ],
)
def test_parse_path_valid_forms(path, parsed):
    assert parse_path(path) == parsed


@pytest.mark.parametrize(
    "path",
    [
        "payload.com.3",
        "payload.inertia",
        "payload",
        "links.panda_link5.length",
        "links..mass",
        "q0",
        "q0.x",
        "gravity",
        "joint_damping.1.2",
        "payload_mass",
    ],
)
def test_parse_path_rejects_bad_forms_naming_the_valid_ones(path):
    with pytest.raises(ValueError, match=re.escape("valid paths: payload.mass, payload.com.I")):
        parse_path(path)


def test_parse_path_rejects_leading_zeros():
    with pytest.raises(ValueError, match="without leading zeros"):
        parse_path("q0.01")


def test_family_checks_paths_against_the_robot():
    robot = build_robot(panda_spec())
    with pytest.raises(ValueError, match=re.escape("planned joints 0..6")):
        RobotFamily(robot, PANDA_Q0, np.zeros(7), ("q0.7",))
    with pytest.raises(ValueError, match="no link 'panda_link0' moves"):
        RobotFamily(robot, PANDA_Q0, np.zeros(7), ("links.panda_link0.mass",))
    with pytest.raises(ValueError, match="no link 'nope'"):
        RobotFamily(robot, PANDA_Q0, np.zeros(7), ("links.nope.mass",))
    with pytest.raises(ValueError, match="no mass to scale"):
        RobotFamily(robot, PANDA_Q0, np.zeros(7), ("links.panda_link8.mass",))
    bare = build_robot(panda_spec(payload_frame=None))
    with pytest.raises(ValueError, match="no payload"):
        RobotFamily(bare, PANDA_Q0, np.zeros(7), ("payload.com.1",))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"joints": (*PANDA_JOINTS[:6], "panda_finger_joint1")}, "only revolute joints"),
        ({"joints": ("panda_joint1", "panda_joint9")}, "no joint 'panda_joint9'"),
        ({"joints": ("panda_joint2", "panda_joint1")}, "not one chain"),
        ({"end_effector_frame": "nowhere"}, "end effector: no frame 'nowhere'"),
        ({"locked": {"panda_joint1": 0.0}}, "both planned and locked"),
        ({"urdf": DATA / "missing.urdf"}, "no URDF file"),
    ],
)
def test_bad_robot_specs_are_value_errors(changes, message):
    if "joints" in changes:
        changes = {**changes, "joint_damping": None}
    with pytest.raises(ValueError, match=message):
        build_robot(panda_spec(**changes))
