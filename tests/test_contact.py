"""The ground wrench of the foot against Pinocchio's RNEA with a free-flyer root held still, its
linear form and state derivatives, and the static centre-of-pressure limit m g x toe."""
import numpy as np
import pinocchio as pin
import pytest

from pinbal.model.body import BUILT_IN_BODIES, load_body
from pinbal.model.contact import Contact, sole_of

G = 9.81


def _random_cases(name, seed, count):
    """(body, contact, q, v, tau) at ``count`` random states and torques of a built-in body."""
    body = load_body(name)
    contact, rng = Contact(body), np.random.default_rng(seed)
    for _ in range(count):
        q = rng.uniform(body.q_lower, body.q_upper)
        yield body, contact, q, rng.normal(size=body.nq), rng.normal(size=body.nq) * body.tau_limit * 0.5


def _root_wrench(body, q, v, tau):
    """(Fx, Fz, My) on the foot from RNEA on the same URDF with a free-flyer root at rest."""
    model = pin.buildModelFromUrdf(str(body.urdf_path), pin.JointModelFreeFlyer())
    data = model.createData()
    a = pin.aba(body.model, body.model.createData(), q, v, tau)
    tau_ff = pin.rnea(model, data, np.concatenate((pin.neutral(model)[:7], q)),
                      np.concatenate((np.zeros(6), v)), np.concatenate((np.zeros(6), a)))
    np.testing.assert_allclose(tau_ff[6:], tau, atol=1e-9)  # the same chain
    return tau_ff[[0, 2, 4]]


@pytest.mark.parametrize("name", BUILT_IN_BODIES)
def test_wrench_equals_free_flyer_rnea_root_wrench(name):
    for body, contact, q, v, tau in _random_cases(name, 3, 10):
        expected = _root_wrench(body, q, v, tau)
        np.testing.assert_allclose(contact.wrench(q, v, tau), expected, rtol=0, atol=1e-9)
        A, b = contact.linear_form(q, v)
        np.testing.assert_allclose(A @ tau + b, expected, rtol=0, atol=1e-9)
        assert contact.wrench(q, v, tau)[2] == pytest.approx(-tau[0], abs=1e-9)  # massless foot, axis 0 -1 0


@pytest.mark.parametrize("name", BUILT_IN_BODIES)
def test_constraint_state_derivative_matches_finite_differences(name):
    for _, contact, q, v, tau in _random_cases(name, 5, 3):
        x = np.concatenate((q, v))

        def value(x):
            C, d = contact.constraint(x)
            return C @ tau - d

        eps = 1e-6
        fd = np.array([(value(x + eps * e) - value(x - eps * e)) / (2 * eps) for e in np.eye(len(x))]).T
        analytic = contact.constraint_jacobian(x, tau)
        np.testing.assert_allclose(analytic, fd, rtol=1e-6, atol=1e-5 * (1 + np.abs(fd).max()))


def test_sole_of_the_built_in_foot_and_the_half_foot():
    full, half = sole_of(load_body("two_link")), sole_of(load_body("two_link", 0.5))
    assert (full.heel, full.toe, full.height) == pytest.approx((-0.1, 0.1, 0.04), abs=1e-12)
    assert (half.heel, half.toe, half.height) == pytest.approx((-0.05, 0.05, 0.04), abs=1e-12)


def _lean_over(body, target_x):
    """Ankle angle (others upright) whose centre of mass is target_x forward of the ankle."""
    model, data = body.model, body.model.createData()
    q = np.zeros(body.nq)
    for _ in range(50):
        com = pin.centerOfMass(model, data, q)
        jacobian = np.asarray(pin.jacobianCenterOfMass(model, data, q)).reshape(3, body.nq)
        q[0] -= (com[0] - target_x) / jacobian[0, 0]
    return q


@pytest.mark.parametrize("name", BUILT_IN_BODIES)
@pytest.mark.parametrize("end", ["toe", "heel"])
def test_static_centre_of_pressure_limit_is_m_g_times_toe_or_heel(name, end):
    """Held at rest over the toe (heel), the static torques (RNEA at a = 0) put the CoP on the
    toe (heel): its ankle torque is m g x toe (heel) and that contact row is exactly active."""
    body = load_body(name)
    contact = Contact(body)
    edge = getattr(contact.sole, end)
    q = _lean_over(body, edge)
    v = np.zeros(body.nq)
    tau = pin.rnea(body.model, body.model.createData(), q, v, v)
    assert tau[0] == pytest.approx(body.total_mass * G * edge, abs=1e-9)
    C, d = contact.constraint(np.concatenate((q, v)))
    row = 0 if end == "toe" else 1
    assert C[row] @ tau - d[row] == pytest.approx(0.0, abs=1e-9)
    assert np.all(np.delete(C @ tau - d, row) < 0.0)  # Fz = m g > 0, Fx = 0: no slip, no lift
    wrench = contact.wrench(q, v, tau)
    np.testing.assert_allclose(wrench[:2], [0.0, body.total_mass * G], atol=1e-9)
    assert contact.centre_of_pressure(wrench) == pytest.approx(edge, abs=1e-12)


@pytest.mark.parametrize("name", ["two_link", "four_link"])
@pytest.mark.parametrize("end", ["toe", "heel"])
def test_upright_at_rest_the_cop_limit_of_the_ankle_is_m_g_times_toe_or_heel(name, end):
    """Upright at rest, Fz = m g whatever the torques; the ankle torque m g x toe (heel) with the
    other joints' torques that keep the centre of mass from accelerating sideways (Fx = 0, the
    least-norm solution) puts the CoP exactly on the toe (heel): its row of C tau <= d is active."""
    body = load_body(name)
    contact = Contact(body)
    x = np.zeros(2 * body.nq)
    A, b = contact.linear_form(x[: body.nq], x[body.nq:])
    m_g = body.total_mass * G
    np.testing.assert_allclose(A[1], 0.0, atol=1e-9)
    np.testing.assert_allclose(b, [0.0, m_g, 0.0], atol=1e-9)
    tau = np.zeros(body.nq)
    tau[0] = m_g * getattr(contact.sole, end)
    tau[1:] = -np.linalg.pinv(A[:1, 1:]) @ (A[:1, :1] @ tau[:1] + b[:1])  # Fx = 0
    wrench = A @ tau + b
    assert wrench[0] == pytest.approx(0.0, abs=1e-9)
    C, d = contact.constraint(x)
    row = 0 if end == "toe" else 1
    assert C[row] @ tau - d[row] == pytest.approx(0.0, abs=1e-9)
    assert contact.centre_of_pressure(contact.wrench(x[: body.nq], x[body.nq:], tau)) == pytest.approx(
        getattr(contact.sole, end), abs=1e-12)


def test_broken_limits_name_the_failure():
    contact = Contact(load_body("one_link"), friction=0.5)
    m_g = 70 * G
    assert contact.broken(np.array([0.0, m_g, 0.0])) == []
    assert contact.broken(np.array([0.0, -1.0, 0.0])) == ["lifts", "slips", "tips"]  # Fz < 0 breaks every limit
    assert contact.broken(np.array([0.6 * m_g, m_g, -0.6 * m_g * -0.04])) == ["slips"]
    assert contact.broken(np.array([0.0, m_g, -0.11 * m_g])) == ["tips"]
