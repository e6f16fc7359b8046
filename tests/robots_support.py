"""An independent model of a URDF problem's robot for the tests (not a test module):
built here from the URDF with Pinocchio alone, no motionuq code."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


class IndependentRobot:
    """The problem's robot rebuilt from its URDF with Pinocchio: the planned joints free,
    every other non-fixed joint locked at its value (a continuous joint as cos, sin), the
    payload a point mass `payload_mass` [kg] (default: the problem's) at its `com` on its
    frame, the problem's gravity. The problem's payload inertia and joint damping are not
    modelled (the tests using this give neither)."""

    def __init__(self, problem, payload_mass: float | None = None) -> None:
        system = problem.system
        assert system.payload.inertia is None and not any(system.joint_damping)
        full = pin.buildModelFromUrdf(system.urdf)
        q_ref = pin.neutral(full)
        lock_ids = []
        for name, value in system.locked:
            joint = full.getJointId(name)
            lock_ids.append(joint)
            start = full.idx_qs[joint]
            if full.nqs[joint] == 2:  # continuous: (cos, sin) of the angle
                q_ref[start : start + 2] = np.cos(value), np.sin(value)
            else:
                q_ref[start] = value
        model = pin.buildReducedModel(full, lock_ids, q_ref) if lock_ids else full
        assert model.nq == system.n_joints  # every remaining joint is planned
        assert [model.names[j] for j in range(1, model.njoints)] == list(system.joints)
        payload = system.payload
        mass = payload.mass if payload_mass is None else payload_mass
        frame = model.frames[model.getFrameId(payload.frame)]
        lever = frame.placement.act(np.array(payload.com, dtype=float))
        model.inertias[frame.parentJoint] += pin.Inertia(mass, lever, np.zeros((3, 3)))
        model.gravity.linear = np.array(system.gravity, dtype=float)
        self.model, self.data = model, model.createData()
        self.spheres = [(model.getFrameId(s.frame), np.array(s.center), s.radius)
                        for s in system.collision]  # fmt: skip
        self.lower, self.upper = model.lowerPositionLimit, model.upperPositionLimit
        self.velocity, self.effort = model.velocityLimit, model.effortLimit

    def centres(self, q: np.ndarray) -> np.ndarray:
        """World centres (n_t, n_pts, 3) [m] of the collision spheres at angles q (n_t, n)."""
        out = np.empty((len(q), len(self.spheres), 3))
        for t, angles in enumerate(q):
            pin.framesForwardKinematics(self.model, self.data, angles)
            for k, (frame, centre, _) in enumerate(self.spheres):
                out[t, k] = self.data.oMf[frame].act(centre)
        return out

    def torques(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Inverse dynamics (n_t, n) [N m] (RNEA) along q, qd, qdd (n_t, n)."""
        return np.array([pin.rnea(self.model, self.data, a, b, c).copy()
                         for a, b, c in zip(q, qd, qdd, strict=True)])  # fmt: skip

    def acceleration(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics (n,) [rad/s^2] (ABA) of one state under torques tau (n,)."""
        return pin.aba(self.model, self.data, q, qd, tau).copy()
