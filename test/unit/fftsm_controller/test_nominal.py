"""The controller's nominal model (fftsm_controller.nominal): reduced zero-momentum terms."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from numpy.typing import NDArray

from fftsm_controller.errors import FftsmControllerError, ModelError
from fftsm_controller.nominal import NominalModel
from fftsm_msgs_py.contract import JOINT_NAMES
from fftsm_sim.description import load_urdf
from fftsm_sim.plant import FreeFloatingPlant


@pytest.fixture(scope='module')
def urdf() -> str:
    return load_urdf()


@pytest.fixture(scope='module')
def nominal(urdf: str) -> NominalModel:
    return NominalModel.from_urdf_string(urdf)


def random_state(rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Joint angles in [-pi, pi] rad and velocities in [-1, 1] rad/s."""
    return rng.uniform(-np.pi, np.pi, 7), rng.uniform(-1.0, 1.0, 7)


def test_the_model_has_a_free_flyer_root_no_gravity_and_the_contract_joints(
        nominal: NominalModel) -> None:
    assert nominal.joint_names == JOINT_NAMES
    assert nominal.model.joints[1].shortname() == 'JointModelFreeFlyer'
    np.testing.assert_array_equal(nominal.model.gravity.vector, np.zeros(6))
    assert pin.computeTotalMass(nominal.model) == pytest.approx(1035.25, rel=1e-14)


def test_h0_is_symmetric_positive_definite_over_random_configurations(
        nominal: NominalModel) -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        q, qdot = random_state(rng)
        H0, _ = nominal.terms(q, qdot)
        np.testing.assert_array_equal(H0, H0.T)
        assert np.linalg.eigvalsh(H0)[0] > 1e-3  # kg*m^2; about 0.5 for this arm


def test_reduced_acceleration_equals_full_aba_for_zero_momentum_states(
        nominal: NominalModel, urdf: str) -> None:
    plant = FreeFloatingPlant(urdf)  # no uncertainty: the same robot
    rng = np.random.default_rng(0)
    for _ in range(50):
        q, qdot = random_state(rng)
        tau = rng.uniform(-100.0, 100.0, 7)  # N*m
        d = rng.uniform(-1.0, 1.0, 7)  # N*m
        plant.reset(q, qdot)  # zero momentum
        H0, C0qdot = nominal.terms(q, qdot)
        qddot_reduced = np.linalg.solve(H0, tau + d - C0qdot)
        np.testing.assert_allclose(qddot_reduced, plant.joint_acceleration(tau, d), rtol=1e-10,
                                   atol=1e-10)


def test_h0_equals_the_plant_reduced_inertia_of_the_same_robot(
        nominal: NominalModel, urdf: str) -> None:
    plant = FreeFloatingPlant(urdf)
    rng = np.random.default_rng(1)
    for _ in range(10):
        q, qdot = random_state(rng)
        plant.reset(q, qdot)
        H0, _ = nominal.terms(q, qdot)
        np.testing.assert_allclose(H0, plant.reduced_inertia(), rtol=1e-12, atol=1e-12)


def test_half_qdot_h0_qdot_is_the_kinetic_energy_of_the_zero_momentum_system(
        nominal: NominalModel, urdf: str) -> None:
    plant = FreeFloatingPlant(urdf)
    rng = np.random.default_rng(2)
    for _ in range(10):
        q, qdot = random_state(rng)
        plant.reset(q, qdot)
        H0, _ = nominal.terms(q, qdot)
        assert 0.5 * qdot @ H0 @ qdot == pytest.approx(plant.kinetic_energy(), rel=1e-12)


def test_c0qdot_is_half_qdot_dh0_qdot_along_qdot(nominal: NominalModel) -> None:
    # Energy balance of the reduced model: qdot . C0 qdot = 1/2 qdot . (dH0/dt) qdot, with dH0/dt
    # from a central difference along qdot (error O(eps^2) ~ 1e-12 relative).
    rng = np.random.default_rng(3)
    eps = 1e-6  # s
    for _ in range(10):
        q, qdot = random_state(rng)
        _, C0qdot = nominal.terms(q, qdot)
        power = float(qdot @ C0qdot)
        H_plus = nominal.terms(q + eps * qdot, qdot)[0].copy()
        H_minus = nominal.terms(q - eps * qdot, qdot)[0].copy()
        H0_dot = (H_plus - H_minus) / (2 * eps)
        assert power == pytest.approx(0.5 * qdot @ H0_dot @ qdot, rel=1e-6, abs=1e-8)


def test_c0qdot_is_quadratic_in_qdot_and_zero_at_rest(nominal: NominalModel) -> None:
    rng = np.random.default_rng(4)
    q, qdot = random_state(rng)
    C1 = nominal.terms(q, qdot)[1].copy()
    C3 = nominal.terms(q, 3.0 * qdot)[1].copy()
    np.testing.assert_allclose(C3, 9.0 * C1, rtol=1e-12, atol=1e-10)
    np.testing.assert_array_equal(nominal.terms(q, np.zeros(7))[1], np.zeros(7))


def test_the_terms_do_not_depend_on_the_base_pose(nominal: NominalModel) -> None:
    # Evaluate the full model at a random base pose and local base twist with fresh data.
    rng = np.random.default_rng(5)
    model = nominal.model
    for _ in range(5):
        q, qdot = random_state(rng)
        H0, C0qdot = (array.copy() for array in nominal.terms(q, qdot))
        x = np.empty(model.nq)
        x[:3] = rng.uniform(-5.0, 5.0, 3)
        quat = rng.normal(size=4)
        x[3:7] = quat / np.linalg.norm(quat)
        x[7:] = q
        M = pin.crba(model, model.createData(), x)
        M = np.triu(M) + np.triu(M, 1).T
        v = np.concatenate([-np.linalg.solve(M[:6, :6], M[:6, 6:] @ qdot), qdot])
        b = pin.nonLinearEffects(model, model.createData(), x, v)
        X = np.linalg.solve(M[:6, :6], M[:6, 6:])
        np.testing.assert_allclose(M[6:, 6:] - M[6:, :6] @ X, H0, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(b[6:] - X.T @ b[:6], C0qdot, rtol=1e-10, atol=1e-10)


def test_the_terms_follow_the_order_of_the_given_joint_names(urdf: str,
                                                             nominal: NominalModel) -> None:
    order = [6, 2, 0, 5, 1, 4, 3]
    names = [JOINT_NAMES[i] for i in order]
    shuffled = NominalModel.from_urdf_string(urdf, names)
    assert shuffled.joint_names == tuple(names)
    rng = np.random.default_rng(6)
    q, qdot = random_state(rng)
    H0, C0qdot = nominal.terms(q, qdot)
    H_s, C_s = shuffled.terms(q[order], qdot[order])
    np.testing.assert_allclose(H_s, H0[np.ix_(order, order)], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(C_s, C0qdot[order], rtol=1e-14, atol=1e-14)


def test_the_returned_arrays_are_buffers_that_the_next_call_overwrites(
        nominal: NominalModel) -> None:
    rng = np.random.default_rng(7)
    q1, qdot1 = random_state(rng)
    q2, qdot2 = random_state(rng)
    H_first, C_first = nominal.terms(q1, qdot1)
    kept = H_first.copy()
    H_second, C_second = nominal.terms(q2, qdot2)
    assert H_second is H_first and C_second is C_first
    assert np.abs(H_second - kept).max() > 1e-3


# -- error paths -------------------------------------------------------------------------------

def test_a_urdf_missing_an_expected_joint_is_rejected_by_name(urdf: str) -> None:
    renamed = urdf.replace('"joint_3"', '"elbow"').replace('"joint_5"', '"wrist"')
    with pytest.raises(ModelError, match=r"lacks the joints \['joint_3', 'joint_5'\]"):
        NominalModel.from_urdf_string(renamed)


def test_a_urdf_with_unexpected_joints_is_rejected_by_name(urdf: str) -> None:
    with pytest.raises(ModelError, match=r"has joints \['joint_7'\] beyond the expected"):
        NominalModel.from_urdf_string(urdf, JOINT_NAMES[:6])


def test_a_urdf_that_does_not_parse_is_rejected(urdf: str) -> None:
    with pytest.raises(ModelError, match=r"cannot parse the robot description \(.*\); it starts "
                                         r"'not a urdf'"):
        NominalModel.from_urdf_string('not a urdf')
    with pytest.raises(ModelError, match='urdf must be the XML text of a URDF, got NoneType'):
        NominalModel.from_urdf_string(None)  # type: ignore[arg-type]


def test_a_model_without_a_free_flyer_root_is_rejected(urdf: str) -> None:
    fixed_base = pin.buildModelFromXML(urdf)
    with pytest.raises(ModelError, match="the model root must be a free-flyer joint, got "
                                         "'JointModelRZ'"):
        NominalModel(fixed_base)


def test_the_errors_are_value_errors_of_the_controller_package() -> None:
    assert issubclass(ModelError, FftsmControllerError)
    assert issubclass(FftsmControllerError, ValueError)


def test_terms_take_any_kind_of_vector_and_the_checked_fast_path_gives_the_same(
        nominal: NominalModel) -> None:
    rng = np.random.default_rng(6)
    q, qdot = rng.uniform(-np.pi, np.pi, 7), rng.uniform(-1.0, 1.0, 7)
    H0, C0qdot = (a.copy() for a in nominal.terms(q, qdot))
    wide = np.repeat(q, 2)
    for kind in ((q.tolist(), qdot.tolist()), (wide[::2], qdot), (q, tuple(qdot))):
        got_H0, got_C0qdot = nominal.terms(*kind)
        np.testing.assert_array_equal(got_H0, H0, err_msg=repr(kind))
        np.testing.assert_array_equal(got_C0qdot, C0qdot, err_msg=repr(kind))


@pytest.mark.parametrize(('q', 'qdot', 'message'), [
    (np.zeros(6), np.zeros(7), r'q must have shape \(7,\), got shape \(6,\)'),
    (np.zeros(7), np.zeros(8), r'qdot must have shape \(7,\), got shape \(8,\)'),
    (np.zeros((1, 7)), np.zeros(7), r'q must have shape \(7,\), got shape \(1, 7\)'),
    (np.full(7, np.nan), np.zeros(7), r'q must be finite, got array\(\[nan'),
    (np.zeros(7), [0, 0, 0, 0, 0, 0, float('inf')], r'qdot must be finite, got \[0, 0, 0, 0, 0, '
                                                   r'0, inf\]'),
    (np.zeros(7), 'fast', "qdot must be 7 finite numbers, got 'fast'"),
])
def test_terms_rejects_bad_state_vectors(nominal: NominalModel, q: object, qdot: object,
                                         message: str) -> None:
    with pytest.raises(ModelError, match=message):
        nominal.terms(q, qdot)  # type: ignore[arg-type]
