"""The three nodes in one executor on the simulated plant, in lockstep.

The run must reproduce contour-sim's sampled mode (config/simulation_1khz.yaml): the same
controller steps on the same states, so the RMS figures agree to 1e-9 (relative).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contour_control.params import load_config
from contour_control.runs import run_one

SIM_1KHZ = Path(__file__).resolve().parents[1] / "config" / "simulation_1khz.yaml"

STEPS = 3000  # duration_s 3.0 at 1 kHz


@pytest.fixture(scope="module")
def contour_sim_run() -> Any:
    config = load_config(SIM_1KHZ)
    return run_one(config, "raw", config.controller.type)


def test_lockstep_reproduces_contour_sim(ros_executor: Any, rclpy_context: Any,
                                         contour_sim_run: Any, ros_helpers: Any) -> None:
    node_kwargs, spin_until = ros_helpers.node_kwargs, ros_helpers.spin_until
    from lifecycle_msgs.msg import State
    from rclpy.lifecycle import TransitionCallbackReturn
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes import ros_common as rc
    from contour_control.nodes.controller_node import ControllerNode
    from contour_control.nodes.planner_node import PlannerNode
    from hardware_bridge.bridge_node import BridgeNode

    planner = PlannerNode(**node_kwargs(rclpy_context))
    controller = ControllerNode(**node_kwargs(rclpy_context, use_sim_time=True))
    bridge = BridgeNode(**node_kwargs(rclpy_context))  # sim, lockstep: the file's section
    for node in (planner, controller, bridge):
        ros_executor.add_node(node)

    tracking: list[list[float]] = []
    contour: list[list[float]] = []
    states: list[float] = []
    probe = controller  # record on the controller node's own context
    probe.create_subscription(Float64MultiArray, "/controller_node/tracking_error",
                              lambda m: tracking.append(list(m.data)), 10000)
    probe.create_subscription(Float64MultiArray, "/controller_node/contour_error",
                              lambda m: contour.append(list(m.data)), 10000)
    probe.create_subscription(JointState, "/joint_states",
                              lambda m: states.append(rc.stamp_seconds(m.header.stamp)),
                              rc.CONTROL_QOS)

    assert spin_until(ros_executor, lambda: controller.core.reference is not None, 10.0)
    assert bridge.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert bridge.trigger_activate() == TransitionCallbackReturn.SUCCESS
    assert bridge._state_machine.current_state[0] == State.PRIMARY_STATE_ACTIVE
    assert spin_until(ros_executor, lambda: bridge.sequencer.counters.steps >= STEPS, 90.0)
    spin_until(ros_executor, lambda: min(len(tracking), len(contour)) > STEPS, 5.0)
    assert bridge.sequencer.counters.watchdog_trips == 0
    assert bridge.bridge.fault is None

    n = STEPS + 1
    assert len(tracking) >= n and len(contour) >= n
    e = np.array(tracking[:n])[:, :2]
    eps = np.array(contour[:n])[:, 0]
    ref = contour_sim_run.result
    np.testing.assert_allclose(e, ref.joint_error[:n], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(eps, ref.contour_error[:n], rtol=1e-9, atol=1e-12)
    rms_e = np.sqrt(np.mean(e**2, axis=0))
    rms_eps = math.sqrt(float(np.mean(eps**2)))
    m = contour_sim_run.metrics
    assert rms_e == pytest.approx(m.rms_joint_error_rad, rel=1e-9)
    assert rms_eps == pytest.approx(m.rms_contour_error_m, rel=1e-9)
    # /clock-stamped states on the 1 ms grid
    assert states and all(abs(t * 1000.0 - round(t * 1000.0)) < 1e-6 for t in states)
