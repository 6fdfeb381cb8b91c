"""The identified nominal (harness.model.dynamics_fit) against pinocchio: joint torques of a known arm
(pinocchio's RNEA with its own inertial parameters, plus known armature, viscous and Coulomb friction
and an offset) along exciting Fourier trajectories; the base parameters the fit finds against those
of the true parameters, the torque it predicts on a motion it was not fitted on, and the same in a
motor current's unit, where each joint's parameters absorb its drive's constant."""
import numpy as np
import pinocchio as pin
import pytest

from harness.model import dynamics_fit as fit_module
from harness.model.dynamics_fit import (DynamicsFitError, Motion, base_parameters, fit_path, identify_nominal,
                                        model_parameters, predict, random_states, read_nominal_fit, regressor,
                                        write_nominal_fit)
from harness.model.robots import load_robot

STEP = 0.008
NOISE = 0.05          # N·m, per sample and joint


def fourier_motion(robot, rng, seconds=10.0, amplitude=0.6, harmonics=5, base=0.1):
    """q, qd, qdd of a finite Fourier series (Swevers' exciting trajectories), exact derivatives,
    about the middle of each joint's range."""
    t = np.arange(0.0, seconds, STEP)
    n = robot.model.nv
    w = 2 * np.pi * base
    q, qd, qdd = (np.zeros((len(t), n)) for _ in range(3))
    middle = np.clip(0.5 * (robot.lower + robot.upper), -1.0, 1.0)
    for k in range(n):
        q[:, k] = middle[k]
        for h in range(1, harmonics + 1):
            a, b = rng.normal(0.0, amplitude / h, 2)
            wh = w * h
            q[:, k] += a / wh * np.sin(wh * t) - b / wh * np.cos(wh * t)
            qd[:, k] += a * np.cos(wh * t) + b * np.sin(wh * t)
            qdd[:, k] += -a * wh * np.sin(wh * t) + b * wh * np.cos(wh * t)
    return q, qd, qdd


def true_parameters(robot):
    """The arm's own inertial parameters, its drive's friction and armature, and an offset per joint."""
    d = robot.drive
    theta = model_parameters(robot.model, d.armature, d.viscous * np.linspace(0.5, 1.5, robot.model.nv),
                             d.coulomb * np.linspace(1.5, 0.5, robot.model.nv))
    n = robot.model.nv
    theta[10 * n + 3::4] = np.linspace(-0.3, 0.3, n)
    return theta


def rnea_torques(robot, q, qd, qdd, theta):
    """pinocchio's RNEA of the arm plus the drive terms of theta: the oracle, not the regressor."""
    n = robot.model.nv
    data = robot.model.createData()
    drive = theta[10 * n:].reshape(n, 4)
    tau = np.array([pin.rnea(robot.model, data, a, b, c) for a, b, c in zip(q, qd, qdd)])
    return tau + drive[:, 0] * qdd + drive[:, 1] * qd + drive[:, 2] * np.tanh(qd / fit_module.COULOMB_VELOCITY) \
        + drive[:, 3]


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5")


def motions(robot, noise, scale=1.0, count=3, seed=1):
    rng = np.random.default_rng(seed)
    theta = true_parameters(robot)
    out = []
    for i in range(count):
        q, qd, qdd = fourier_motion(robot, rng)
        tau = rnea_torques(robot, q, qd, qdd, theta) + rng.normal(0.0, noise, q.shape)
        out.append(Motion(q, qd, qdd, tau / scale, f"log{i}"))
    return out, theta


def prior_of(robot):
    """The fit's prior: the arm's inertias 30 % heavier, no friction, no armature (a wrong model)."""
    prior = model_parameters(robot.model, np.zeros(6), np.zeros(6), np.zeros(6))
    prior[:60] *= 1.3
    return prior


def test_the_regressor_is_pinocchios_rnea_plus_the_drive(ur5):
    q, qd, qdd = random_states(ur5.model, ur5.lower, ur5.upper, samples=20, seed=4)
    theta = true_parameters(ur5)
    np.testing.assert_allclose(predict(regressor(ur5.model, q, qd, qdd), np.tile(theta, (6, 1))),
                               rnea_torques(ur5, q, qd, qdd, theta), rtol=0, atol=1e-10)


def test_base_parameters_are_recovered_without_noise(ur5):
    """Noise-free torques: every base parameter of every joint's row within 1e-4 of the true
    parameters' (in their units: kg m², kg m, N·m s, N·m), the cross-validated residual under 1e-3 N·m."""
    logs, theta = motions(ur5, noise=0.0)
    fit = identify_nominal(ur5.model, prior_of(ur5), logs, "N·m", "ur5", ur5.lower, ur5.upper)
    states = regressor(ur5.model, *random_states(ur5.model, ur5.lower, ur5.upper))
    for k in range(6):
        base = base_parameters(states, k)
        assert len(base.base) < len(fit_module._columns_of_joint(6, k))       # some are combinations
        np.testing.assert_allclose(base.of(fit.theta[k]), base.of(theta), rtol=0, atol=1e-4, err_msg=f"joint {k + 1}")
    assert np.all(fit.residual_rms < 1e-3), fit.residual_rms
    assert fit.validation == "leave one of 3 logs out"


@pytest.mark.parametrize("unit, scale", [("N·m", np.ones(6)), ("A", np.array([8.0, 12.0, 10.0, 4.0, 4.0, 3.0]))])
def test_the_fit_predicts_held_out_motion_and_absorbs_a_drive_constant(ur5, unit, scale):
    """With 0.05 N·m of noise: each base parameter (times the drive's constant, for a current) within
    0.06 of the truth's; on a fourth motion it was not fitted on, the predicted signal within 0.4 of
    the noise's rms of the noise-free truth (in the unit), and the cross-validated residual within
    1.5 times the noise's rms, where the built-in model (here 30 % heavy, no friction) leaves far more."""
    logs, theta = motions(ur5, NOISE, scale)
    fit = identify_nominal(ur5.model, prior_of(ur5), logs, unit, "ur5", ur5.lower, ur5.upper, newton_metres=unit == "N·m")
    states = regressor(ur5.model, *random_states(ur5.model, ur5.lower, ur5.upper))
    for k in range(6):
        base = base_parameters(states, k)
        np.testing.assert_allclose(base.of(fit.theta[k]) * scale[k], base.of(theta), rtol=0, atol=0.06,
                                   err_msg=f"joint {k + 1}")
    q, qd, qdd = fourier_motion(ur5, np.random.default_rng(99))
    truth = rnea_torques(ur5, q, qd, qdd, theta) / scale
    error = np.sqrt(np.mean((fit.predict(ur5.model, q, qd, qdd) - truth) ** 2, axis=0))
    assert np.all(error < 0.4 * NOISE / scale), error * scale
    assert np.all(fit.residual_rms < 1.5 * NOISE / scale), fit.residual_rms * scale
    assert np.all(fit.model_rms > 5 * fit.residual_rms), (fit.model_rms, fit.residual_rms)
    assert np.all(fit.r_squared > 0.98)
    n = 6
    masses = fit.theta[:, :10 * n].reshape(n, n, 10)[:, :, 0]
    friction = fit.theta[:, 10 * n:].reshape(n, n, 4)[np.arange(n), np.arange(n), :3]
    assert np.all(masses >= 0) and np.all(friction >= 0)


def test_a_log_too_poor_for_the_arm_keeps_the_prior(ur5):
    """A log of one slow joint's move cannot tell the others' parameters from noise: the cross-validation
    keeps the prior's, and the fit predicts another motion no worse than the prior (here the truth)."""
    rng = np.random.default_rng(5)
    t = np.arange(0, 4, STEP)
    q = np.tile(np.clip(0.5 * (ur5.lower + ur5.upper), -1, 1), (len(t), 1))
    q[:, 0] += 0.3 * np.sin(0.5 * t)
    qd = np.zeros_like(q)
    qd[:, 0] = 0.15 * np.cos(0.5 * t)
    qd[:, 1:] = 1e-3 * np.cos(t)[:, None]          # moving, barely
    qdd = np.zeros_like(q)
    theta = true_parameters(ur5)
    tau = rnea_torques(ur5, q, qd, qdd, theta) + rng.normal(0, NOISE, q.shape)
    fit = identify_nominal(ur5.model, theta, [Motion(q, qd, qdd, tau)], "N·m", "ur5", ur5.lower, ur5.upper)
    assert fit.validation == "5-fold, contiguous blocks"
    q2, qd2, qdd2 = fourier_motion(ur5, np.random.default_rng(6), amplitude=0.3)
    truth = rnea_torques(ur5, q2, qd2, qdd2, theta)
    error = np.sqrt(np.mean((fit.predict(ur5.model, q2, qd2, qdd2) - truth) ** 2, axis=0))
    signal = np.sqrt(np.mean(truth ** 2, axis=0))
    assert np.all(error < 0.05 * signal), (error, signal)


def test_too_few_samples_or_a_joint_that_never_moves_are_refused(ur5):
    q, qd, qdd = fourier_motion(ur5, np.random.default_rng(2), seconds=2.0)
    tau = rnea_torques(ur5, q, qd, qdd, true_parameters(ur5))
    with pytest.raises(DynamicsFitError, match="60 samples: .* takes at least 120"):
        identify_nominal(ur5.model, prior_of(ur5), [Motion(q[:60], qd[:60], qdd[:60], tau[:60])], "N·m", "ur5",
                         ur5.lower, ur5.upper)
    qd[:, 3] = 0.0
    with pytest.raises(DynamicsFitError, match="joint 4 does not move"):
        identify_nominal(ur5.model, prior_of(ur5), [Motion(q, qd, qdd, tau)], "N·m", "ur5", ur5.lower, ur5.upper)


def test_the_fit_file_round_trips_and_names_what_does_not_fit(ur5, tmp_path):
    logs, _ = motions(ur5, NOISE, count=2)
    fit = identify_nominal(ur5.model, prior_of(ur5), logs, "N·m", "ur5", ur5.lower, ur5.upper)
    path = write_nominal_fit(fit_path(tmp_path / "reference.csv"), fit)
    assert path.name == "reference.nominal.json"
    back = read_nominal_fit(path, "ur5", 6)
    np.testing.assert_array_equal(back.theta, fit.theta)
    np.testing.assert_array_equal(back.residual_rms, fit.residual_rms)
    assert back.summary() == fit.summary() and back.unit == "N·m"
    with pytest.raises(ValueError, match="reference.nominal.json' is of the robot 'ur5', the cell's is 'ur10'"):
        read_nominal_fit(path, "ur10")
    with pytest.raises(ValueError, match="is of 6 joints, the cell's robot has 7"):
        read_nominal_fit(path, None, 7)
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ValueError, match="bad.json': cannot be read"):
        read_nominal_fit(tmp_path / "bad.json")
    with pytest.raises(ValueError, match="teach with nominal = \"identified\" writes it"):
        read_nominal_fit(tmp_path / "none.json")


def test_the_nominal_rule_pools_the_joints_and_never_takes_zero():
    """nominal_verdict: sqrt(sum of deviation squares / sum of signal squares) against USABLE_RATIO; the
    matcher it sets only where the cell file names none, a warning where it names KA-mDTW."""
    from harness.commission.logs.nominal_check import USABLE_RATIO, default_method, nominal_verdict
    rng = np.random.default_rng(8)
    signal = rng.normal(0, [5.0, 50.0, 1.0], (500, 3))
    for share in (0.2, 0.6):
        deviation = share * signal
        verdict = nominal_verdict(np.sum(deviation ** 2, axis=0), np.sum(signal ** 2, axis=0), "columns", "logs")
        assert verdict.ratio == pytest.approx(np.linalg.norm(deviation) / np.linalg.norm(signal), rel=1e-12)
        assert verdict.usable == (share <= USABLE_RATIO)
        assert default_method(verdict, {}) == ((None, None) if verdict.usable else ("mdtw", None))
    zero = nominal_verdict(np.zeros(3), np.ones(3), "zero", "logs")       # a zero deviation: still no nominal
    assert not zero.usable
    method, warning = default_method(zero, {"method": "ka-mdtw"})
    assert method is None and 'method = "ka-mdtw" divides the deviation' in warning
    assert default_method(zero, {"method": "mdtw"}) == (None, None)
