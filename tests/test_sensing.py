"""The F/T estimate: low-pass filter, gravity compensation, the shift to S, zeroing."""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, lfilter, lfilter_zi

from cabclean.config import ToolConfig
from cabclean.control.frames import gravity_wrench_F
from cabclean.control.sensing import ContactWrenchEstimator, LowPass
from cabclean.control.tool import ToolModel

DT = 0.001


def test_low_pass_equals_scipy_butterworth_started_at_rest() -> None:
    x = np.random.default_rng(0).normal(size=(400, 6)) + 3.0
    low_pass = LowPass(40.0, DT, 6)
    ours = np.array([low_pass(row) for row in x])
    b, a = butter(2, 40.0, fs=1 / DT)
    zi = lfilter_zi(b, a)
    theirs = np.column_stack([lfilter(b, a, x[:, i], zi=zi * x[0, i])[0] for i in range(6)])
    np.testing.assert_allclose(ours, theirs, atol=1e-12)


def test_tool_weight_alone_reads_as_no_contact() -> None:
    tool = ToolModel.from_config(ToolConfig())
    estimator = ContactWrenchEstimator(tool, 40.0, DT)
    R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # tool axis horizontal
    reading = gravity_wrench_F(tool.mass_kg, tool.com_F(0.0), R)
    np.testing.assert_allclose(estimator(reading, R, 0.0), np.zeros(6), atol=1e-12)


def test_tare_removes_a_constant_bias_from_later_estimates() -> None:
    tool = ToolModel.from_config(ToolConfig())
    estimator = ContactWrenchEstimator(tool, 40.0, DT)
    R = np.eye(3)
    weight = gravity_wrench_F(tool.mass_kg, tool.com_F(0.0), R)
    bias = np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.0])
    for _ in range(3000):  # at rest for three seconds, as before a real zeroing
        estimator(weight + bias, R, 0.0)
    estimator.tare()
    push = np.array([0.0, 0.0, -20.0, 0.0, 0.0, 0.0])  # the sensor pushed back by 20 N
    for _ in range(500):
        estimate = estimator(weight + bias + push, R, 0.0)
    assert abs(estimate[2] - 20.0) < 1e-6
