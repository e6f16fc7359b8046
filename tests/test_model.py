"""ArmFamily.batch (motionuq.models.planar.family):
uncertain parameter paths land where they should."""

from __future__ import annotations

import numpy as np
import pytest
from tests_support import rounding_tolerance

from motionuq.models.planar.family import ArmFamily

N_SAMPLES = 6
# rounding: m l^2 / 12 is three correctly rounded operations on exact inputs (a square,
# a product, a quotient), each within 1 ulp of its result -> a relative rounding_tolerance
# of 3 operations (the floor, 1e-13, applies).
ROD_RTOL = rounding_tolerance(1.0, 3)


def family(uncertain_paths: tuple[str, ...] = ()) -> ArmFamily:
    """Three links: links 1 and 2 uniform rods, link 0 with an explicit com and inertia."""
    lengths = np.array([0.8, 1.0, 1.2])
    masses = np.array([2.0, 1.0, 0.5])
    com = np.array([0.3, 0.5, 0.6])  # link 0: 0.3 != 0.8 / 2
    inertia = np.array([0.2, 1.0 / 12, 0.5 * 1.44 / 12])  # link 0: explicit
    return ArmFamily(
        lengths=lengths,
        masses=masses,
        com=com,
        inertia=inertia,
        payload=1.0,
        gravity=9.81,
        damping=np.array([0.1, 0.2, 0.3]),
        q0=np.array([np.pi / 6, np.pi / 6, 0.0]),
        qd0=np.array([0.0, 0.1, 0.0]),
        uncertain_paths=uncertain_paths,
    )


def test_nominal_is_a_batch_of_one():
    fam = family()
    params, x0 = fam.nominal()
    assert params.n_samples == 1 and params.n_joints == 3
    # identity: lengths, payload, gravity, damping and x0 are copies of the nominal values
    # (np.tile / np.full / np.concatenate), no arithmetic.
    np.testing.assert_array_equal(params.lengths[0], fam.lengths)  # identity, above
    np.testing.assert_array_equal(params.payload, [1.0])  # identity: a copy
    np.testing.assert_array_equal(params.gravity, [9.81])  # identity: a copy
    np.testing.assert_array_equal(params.damping[0], fam.damping)  # identity: a copy
    np.testing.assert_array_equal(x0, np.concatenate([fam.q0, fam.qd0])[None])  # identity: copy
    # Links 1 and 2 are uniform rods, so their com (l/2) and inertia (m l^2/12) are
    # recomputed from the length and mass, a different computation from the literals in
    # family(): com l/2 is one operation (exact in binary, but held to the floor here), the
    # inertia three (ROD_RTOL). Link 0 is explicit and copied.
    np.testing.assert_allclose(params.com[0], fam.com, rtol=rounding_tolerance(1.0, 1))
    np.testing.assert_allclose(params.inertia[0], fam.inertia, rtol=ROD_RTOL)


def test_uncertain_columns_land_in_place():
    paths = ("payload_mass", "gravity", "links.1.length", "q0.0", "qd0.2", "joint_damping.1")
    fam = family(paths)
    rng = np.random.default_rng(0)
    theta = np.column_stack(
        [
            rng.uniform(0.5, 1.5, N_SAMPLES),
            rng.uniform(9.0, 10.0, N_SAMPLES),
            rng.uniform(0.9, 1.1, N_SAMPLES),
            rng.uniform(0.5, 0.55, N_SAMPLES),
            rng.uniform(-1.0, 1.0, N_SAMPLES),
            rng.uniform(0.0, 0.5, N_SAMPLES),
        ]
    )
    params, x0 = fam.batch(theta)
    assert x0.shape == (N_SAMPLES, 6)
    # identity: each call below compares values copied from theta or the nominal arrays
    # (np.tile, column assignment, np.concatenate), not computed: exact equality is the
    # claim.
    np.testing.assert_array_equal(params.payload, theta[:, 0])  # identity, above
    np.testing.assert_array_equal(params.gravity, theta[:, 1])  # identity: a copy
    np.testing.assert_array_equal(params.lengths[:, 1], theta[:, 2])  # identity: a copy
    np.testing.assert_array_equal(params.lengths[:, [0, 2]], np.tile(fam.lengths[[0, 2]],
                                                                     (N_SAMPLES, 1)))  # identity
    np.testing.assert_array_equal(x0[:, 0], theta[:, 3])  # identity: a copy
    np.testing.assert_array_equal(x0[:, 1:3], np.tile(fam.q0[1:], (N_SAMPLES, 1)))  # identity
    np.testing.assert_array_equal(x0[:, 5], theta[:, 4])  # identity: a copy
    np.testing.assert_array_equal(x0[:, 3:5], np.tile(fam.qd0[:2], (N_SAMPLES, 1)))  # identity
    np.testing.assert_array_equal(params.damping[:, 1], theta[:, 5])  # identity: a copy
    np.testing.assert_array_equal(params.damping[:, [0, 2]], np.tile(fam.damping[[0, 2]],
                                                                     (N_SAMPLES, 1)))  # identity
    np.testing.assert_array_equal(params.masses, np.tile(fam.masses, (N_SAMPLES, 1)))  # identity
    # The family's own nominal arrays are not modified by a batch.
    # identity: the same literals, and the same expression np.pi / 6, as in family().
    np.testing.assert_array_equal(fam.lengths, [0.8, 1.0, 1.2])  # identity, above
    np.testing.assert_array_equal(fam.q0, [np.pi / 6, np.pi / 6, 0.0])  # identity, above


def test_uniform_rod_stays_uniform_when_its_length_varies():
    fam = family(("links.1.length", "links.2.mass"))
    theta = np.column_stack([np.linspace(0.9, 1.1, N_SAMPLES), np.linspace(0.4, 0.6, N_SAMPLES)])
    params, _ = fam.batch(theta)
    # rounding: l/2 is one operation, m l^2 / 12 three (ROD_RTOL), on exact inputs, both
    # sides; relative tolerances alone (assert_allclose's atol is 0): the values are far
    # from zero.
    np.testing.assert_allclose(params.com[:, 1], theta[:, 0] / 2,
                               rtol=rounding_tolerance(1.0, 1))
    np.testing.assert_allclose(params.inertia[:, 1], fam.masses[1] * theta[:, 0] ** 2 / 12,
                               rtol=ROD_RTOL)
    # A uniform rod whose mass varies keeps com = l/2 and I = m l^2 / 12 with the new m.
    np.testing.assert_allclose(params.com[:, 2], fam.lengths[2] / 2,
                               rtol=rounding_tolerance(1.0, 1))
    np.testing.assert_allclose(params.inertia[:, 2], theta[:, 1] * fam.lengths[2] ** 2 / 12,
                               rtol=ROD_RTOL)


def test_explicit_com_and_inertia_stay_when_length_varies():
    fam = family(("links.0.length", "links.0.mass"))
    theta = np.column_stack([np.linspace(0.7, 0.9, N_SAMPLES), np.linspace(1.5, 2.5, N_SAMPLES)])
    params, _ = fam.batch(theta)
    # identity: sampled values and explicit com/inertia are copied (column assignment,
    # np.tile, np.where), never recomputed: exact equality is the claim.
    np.testing.assert_array_equal(params.lengths[:, 0], theta[:, 0])  # identity, above
    np.testing.assert_array_equal(params.masses[:, 0], theta[:, 1])  # identity, above
    np.testing.assert_array_equal(params.com[:, 0], fam.com[0])  # identity: a copy
    np.testing.assert_array_equal(params.inertia[:, 0], fam.inertia[0])  # identity: a copy


def test_uncertain_com_becomes_explicit_and_inertia_stays_a_rod():
    fam = family(("links.1.com", "links.1.length"))
    theta = np.column_stack([np.linspace(0.3, 0.7, N_SAMPLES), np.linspace(0.9, 1.1, N_SAMPLES)])
    params, _ = fam.batch(theta)
    # The sampled com is used as is (not overwritten by l/2)...
    # identity: a copy of the sample.
    np.testing.assert_array_equal(params.com[:, 1], theta[:, 0])  # identity, above
    # ...while the inertia, nominally a rod's, follows the sampled length (ROD_RTOL).
    np.testing.assert_allclose(params.inertia[:, 1], fam.masses[1] * theta[:, 1] ** 2 / 12,
                               rtol=ROD_RTOL)


def test_uncertain_inertia_becomes_explicit():
    fam = family(("links.2.inertia", "links.2.length"))
    theta = np.column_stack([np.linspace(0.05, 0.1, N_SAMPLES), np.linspace(1.1, 1.3, N_SAMPLES)])
    params, _ = fam.batch(theta)
    np.testing.assert_array_equal(params.inertia[:, 2], theta[:, 0])  # identity: a copy
    # rounding: l/2, one operation.
    np.testing.assert_allclose(params.com[:, 2], theta[:, 1] / 2,
                               rtol=rounding_tolerance(1.0, 1))


def test_explicit_paths_override_family_paths():
    fam = family(("payload_mass",))
    params, _ = fam.batch(np.array([[9.0]]), paths=("gravity",))
    # identity: both values are copies (of the sample and of the nominal payload).
    np.testing.assert_array_equal(params.gravity, [9.0])  # identity, above
    np.testing.assert_array_equal(params.payload, [1.0])  # identity, above


@pytest.mark.parametrize("path", ["links.1.colour", "links.1", "q1.0", "payload", "gravity.0"])
def test_unknown_path_rejected(path):
    with pytest.raises(ValueError, match="not an uncertain parameter path"):
        family((path,)).batch(np.ones((2, 1)))
