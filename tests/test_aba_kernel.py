"""The compiled Articulated-Body Algorithm (motionuq.models.urdf.aba_kernel) held to
independent references: Pinocchio's own ABA on the Panda and the UR5 motionuq builds
(payloads differing per system, with and without rotor inertias) and on a hand-built
tree of unaligned revolute joints, the residual M qdd + h - tau by Pinocchio's CRBA and
RNEA, and the closed form of a pendulum; and `chain_arrays` refusing what the kernel
cannot run.

Error bound of a computed qdd (`_qdd_bound`). ABA evaluates qdd = M^-1 (tau - h) through
~OPERATIONS_PER_BODY roundings per body and pass (tests/test_urdf_dynamics.py's count);
as for a linear solve, its result is the exact one of a problem perturbed by eps = 4u x
that count relative to the operands, M by eps |M| and the right-hand side by eps x its
operand size s = |tau| + |h| + W L (W the robot's weight, L its reach: the backward pass
carries forces of that size), so

    |qdd - qdd_exact| <= eps (cond(M) |qdd| + |M^-1| s)       (infinity norms),

and two implementations differ by at most twice that.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from tests_support import ROOT, rounding_tolerance

from motionuq.models.urdf.aba_kernel import aba, chain_arrays, work_shape
from motionuq.nlp.assemble import build_model
from motionuq.spec import load_problem

ROBOTS = Path(ROOT) / "configs" / "robots"
OPERATIONS_PER_BODY = 60  # rounding: as tests/test_urdf_dynamics.py (RNEA / CRBA / ABA)
STATES_PER_SYSTEM = 100
GRAVITY = 9.81


def _models(path: Path, theta: np.ndarray) -> tuple[pin.Model, ...]:
    """The systems motionuq builds for a problem file at parameter samples theta."""
    return build_model(load_problem(path)).systems(theta).models


@pytest.fixture(scope="module")
def panda() -> tuple[pin.Model, ...]:
    """Three Panda systems: payload mass 0.5-2.5 kg, its centre 5-20 cm beyond the hand."""
    theta = np.array([[0.5, 0.05], [1.4, 0.2], [2.5, 0.12]])
    return _models(ROBOTS / "panda-table-com.yaml", theta)


@pytest.fixture(scope="module")
def ur5() -> tuple[pin.Model, ...]:
    """Two UR5 systems, payload 1 and 3 kg."""
    return _models(ROBOTS / "ur5-shelf.yaml", np.array([[1.0], [3.0]]))


def _with_armature(models: tuple[pin.Model, ...], armature: np.ndarray) -> list[pin.Model]:
    """Copies of the models with rotor inertias `armature` (n,) [kg m^2]."""
    copies = [pin.Model(model) for model in models]
    for model in copies:
        model.armature = np.asarray(armature, dtype=float)
    return copies


def _reach(model: pin.Model) -> float:
    """An upper bound [m] of any body's centre of mass's distance from the base."""
    placements = sum(np.linalg.norm(model.jointPlacements[j].translation)
                     for j in range(1, model.njoints))  # fmt: skip
    return placements + max(
        np.linalg.norm(model.inertias[j].lever) for j in range(1, model.njoints)
    )


def _qdd_bound(model: pin.Model, data: pin.Data, q, v, tau, qdd) -> tuple[float, float]:
    """Twice the module docstring's bound of |qdd - exact| (rad/s^2), and the matching
    bound of the residual |M qdd + h - tau| (N m): eps (|M| |qdd| + s) each side."""
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T  # Pinocchio fills the upper triangle
    inverse = np.linalg.inv(mass)
    bias = pin.nonLinearEffects(model, data, q, v)
    weight = pin.computeTotalMass(model) * np.linalg.norm(model.gravity.linear)
    size = np.abs(tau).max() + np.abs(bias).max() + weight * _reach(model)
    eps = rounding_tolerance(1.0, OPERATIONS_PER_BODY * model.nv)
    norm = lambda a: np.abs(a).sum(axis=1).max()  # noqa: E731 (infinity norm)
    condition = norm(mass) * norm(inverse)
    bound = 2.0 * eps * (condition * np.abs(qdd).max() + norm(inverse) * size)
    residual = 2.0 * eps * (norm(mass) * np.abs(qdd).max() + size)
    return bound, residual


def _kernel(models) -> callable:
    """qdd(s, q, v, tau) of system s by the kernel."""
    chain, inertia, gravity = chain_arrays(models)
    n = chain.n_joints
    out, work = np.empty(n), np.empty(work_shape(n))

    def qdd(s: int, q, v, tau) -> np.ndarray:
        aba(n, chain.parents, chain.rotation, chain.translation, chain.axis, chain.armature,
            inertia[s], gravity[s], q, v, tau, out, work)  # fmt: skip
        return out.copy()

    return qdd


def _check_against_pinocchio(models, seed: int) -> float:
    """Assert the kernel's qdd against pin.aba, and its residual by CRBA and RNEA, at
    random states (q within the limits, rates up to the velocity limits, torques up to
    the effort limits) of every system; the largest error relative to its bound."""
    kernel = _kernel(models)
    rng = np.random.default_rng(seed)
    worst = 0.0
    for s, model in enumerate(models):
        data = model.createData()
        lower = np.maximum(model.lowerPositionLimit, -np.pi)
        upper = np.minimum(model.upperPositionLimit, np.pi)
        for _ in range(STATES_PER_SYSTEM):
            q = rng.uniform(lower, upper)
            v = rng.uniform(-1.0, 1.0, model.nv) * model.velocityLimit
            tau = rng.uniform(-1.0, 1.0, model.nv) * model.effortLimit
            qdd = kernel(s, q, v, tau)
            reference = pin.aba(model, data, q, v, tau).copy()
            bound, residual_bound = _qdd_bound(model, data, q, v, tau, reference)
            error = np.abs(qdd - reference).max()
            assert error <= bound, (s, q, v, tau, error, bound)
            # M qdd + h = tau: CRBA (plus the armature) and RNEA at zero acceleration.
            mass = pin.crba(model, data, q)
            mass = np.triu(mass) + np.triu(mass, 1).T
            residual = mass @ qdd + pin.rnea(model, data, q, v, np.zeros(model.nv)) - tau
            assert np.abs(residual).max() <= residual_bound, (s, residual, residual_bound)
            worst = max(worst, error / bound)
    return worst


def test_the_panda_kernel_matches_pinocchio(panda) -> None:
    _check_against_pinocchio(panda, seed=1)


def test_the_panda_kernel_matches_pinocchio_with_rotor_inertias(panda) -> None:
    # Pinocchio adds the armature to D_i = S^T IA S, i.e. to M's diagonal.
    armature = np.array([0.3, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1])
    _check_against_pinocchio(_with_armature(panda, armature), seed=2)


def test_the_ur5_kernel_matches_pinocchio(ur5) -> None:
    _check_against_pinocchio(ur5, seed=3)


def _random_tree(rng: np.random.Generator) -> pin.Model:
    """Six bodies on revolute joints of every kind (RX, RY, RZ, unaligned) in a tree
    (joints 2 and 4 branch off joint 1, joints 5 and 6 off joint 4; numbered depth first,
    as Pinocchio's CRBA needs), random placements, inertias and armature, a tilted
    gravity."""
    model = pin.Model()
    axes = [a / np.linalg.norm(a) for a in rng.normal(size=(3, 3))]  # Pinocchio wants unit axes
    kinds = [pin.JointModelRX(), pin.JointModelRevoluteUnaligned(axes[0]),
             pin.JointModelRY(), pin.JointModelRevoluteUnaligned(axes[1]),
             pin.JointModelRZ(), pin.JointModelRevoluteUnaligned(axes[2])]  # fmt: skip
    parents = [0, 1, 2, 1, 4, 4]
    for k, (kind, parent) in enumerate(zip(kinds, parents, strict=True)):
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.uniform(-0.3, 0.3, 3))
        joint = model.addJoint(parent, kind, placement, f"j{k}")
        root = rng.normal(size=(3, 3))
        rotational = root @ root.T * 0.01 + 0.001 * np.eye(3)
        inertia = pin.Inertia(rng.uniform(0.5, 3.0), rng.uniform(-0.2, 0.2, 3), rotational)
        model.appendBodyToJoint(joint, inertia, pin.SE3.Identity())
    model.armature = rng.uniform(0.0, 0.2, model.nv)
    model.gravity.linear = np.array([1.0, -2.0, -9.5])
    model.lowerPositionLimit[:] = -np.pi
    model.upperPositionLimit[:] = np.pi
    model.velocityLimit[:] = 3.0
    model.effortLimit[:] = 20.0
    return model


def test_a_tree_of_unaligned_joints_matches_pinocchio() -> None:
    model = _random_tree(np.random.default_rng(4))
    assert list(chain_arrays([model])[0].parents) == [-1, 0, 1, 0, 3, 3]  # exact: indices
    _check_against_pinocchio((model,), seed=5)


def test_a_pendulum_obeys_its_closed_form() -> None:
    # A rod turning about y, its centre of mass l beyond the axis along x, under gravity
    # -g z: at angle q the centre sits at l (cos q, 0, -sin q), gravity's moment about y
    # is m g l cos q, and (I_yy + m l^2 + armature) qdd = tau + m g l cos q (no velocity
    # term: one axis).
    mass, lever, i_yy, armature = 2.0, 0.4, 0.05, 0.3
    model = pin.Model()
    joint = model.addJoint(
        0, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.1, 0.2, 0.5])), "j"
    )
    body = pin.Inertia(mass, np.array([lever, 0.0, 0.0]), np.diag([0.02, i_yy, 0.04]))
    model.appendBodyToJoint(joint, body, pin.SE3.Identity())
    model.armature = np.array([armature])
    model.gravity.linear = np.array([0.0, 0.0, -GRAVITY])
    kernel = _kernel([model])
    total = i_yy + mass * lever**2 + armature
    for q, v, tau in [(0.0, 0.0, 0.0), (0.7, 2.0, 1.5), (-2.1, -5.0, -3.0), (np.pi / 2, 1.0, 0.0)]:
        qdd = kernel(0, np.array([q]), np.array([v]), np.array([tau]))[0]
        exact = (tau + mass * GRAVITY * lever * np.cos(q)) / total
        # rounding: ~100 operations of the kernel (a sin and a cos among them) on the
        # operand scale (|tau| + m g l) / total.
        scale = (abs(tau) + mass * GRAVITY * lever) / total
        assert abs(qdd - exact) <= rounding_tolerance(scale, 100), (q, qdd, exact)


def test_chain_arrays_reads_the_bodies(panda) -> None:
    _, inertia, gravity = chain_arrays(panda)
    assert inertia.shape == (3, 7, 10) and gravity.shape == (3, 3)  # exact: shapes
    for s, model in enumerate(panda):
        for j in range(7):
            body = model.inertias[j + 1]
            row = inertia[s, j]
            rotational = np.array([[row[4], row[5], row[6]], [row[5], row[7], row[8]],
                                   [row[6], row[8], row[9]]])  # fmt: skip
            # exact: the rows are copies of Pinocchio's numbers (the rotational inertia
            # about the centre of mass, Pinocchio's `Inertia.inertia`).
            assert np.array_equal(row[:4], [body.mass, *body.lever])
            assert np.array_equal(rotational, body.inertia)  # exact: copies
        assert np.array_equal(gravity[s], model.gravity.linear)  # exact: a copy
    # The payloads differ: the hand's body (joint 7) differs between the systems.
    assert inertia[0, 6, 0] != inertia[1, 6, 0]


def test_chain_arrays_refuses_a_prismatic_joint_or_a_long_axis() -> None:
    model = pin.Model()
    first = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "turn")
    model.appendBodyToJoint(first, pin.Inertia.Random(), pin.SE3.Identity())
    second = model.addJoint(first, pin.JointModelPZ(), pin.SE3.Identity(), "slide")
    model.appendBodyToJoint(second, pin.Inertia.Random(), pin.SE3.Identity())
    assert chain_arrays([model]) is None
    long_axis = pin.Model()
    joint = long_axis.addJoint(0, pin.JointModelRevoluteUnaligned(np.array([0.0, 0.0, 2.0])),
                               pin.SE3.Identity(), "turn")  # fmt: skip
    long_axis.appendBodyToJoint(joint, pin.Inertia.Random(), pin.SE3.Identity())
    assert chain_arrays([long_axis]) is None


def test_chain_arrays_refuses_models_of_different_kinematics(panda) -> None:
    assert chain_arrays(panda) is not None  # same kinematics, other inertias
    moved = pin.Model(panda[1])
    placement = moved.jointPlacements[3]
    moved.jointPlacements[3] = pin.SE3(placement.rotation, placement.translation + 1e-9)
    assert chain_arrays([panda[0], moved]) is None
    geared = _with_armature(panda[:1], np.full(7, 0.1))[0]
    assert chain_arrays([panda[0], geared]) is None
