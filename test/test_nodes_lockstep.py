"""The three nodes in one executor on the simulated plant, in lockstep.

The run must reproduce contour-sim's sampled mode (config/simulation_1khz.yaml): the same
controller steps on the same states, so the joint and contour errors agree to 1e-9
(relative), and so do the RMS figures. It must do so however late the commands come: when
a bridge offers a state again (it does after half the watchdog timeout without a reply, as
on a loaded machine), the controller answers the repeat too, and that second answer can
reach the bridge after it has moved on to the next step; the bridge must still apply each
step's own command. The second test makes both happen on every step. The first runs once
for each form of the contour compensation (``ccc.form``), set on the controller node only.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contour_control.control.cross_coupling import CCC_FORMS
from contour_control.params import load_config
from contour_control.runs import Run, run_one

SIM_1KHZ = Path(__file__).resolve().parents[1] / "config" / "simulation_1khz.yaml"

STEPS = 3000  # duration_s 3.0 at 1 kHz


FILE_FORM = load_config(SIM_1KHZ).controller.ccc.form


@cache
def contour_sim_run(form: str = FILE_FORM) -> Run:
    """contour-sim's sampled run of the file on the raw path, with ``ccc.form`` = ``form``."""
    config = load_config(SIM_1KHZ)
    c = config.controller
    config = replace(config, controller=replace(c, ccc=replace(c.ccc, form=form)))
    return run_one(config, "raw", config.controller.type)


def _lockstep_run(executor: Any, context: Any, helpers: Any, steps: int, late_answers: bool,
                  form: str = FILE_FORM) -> tuple[Any, np.ndarray, np.ndarray, list[float]]:
    """Run planner, controller and bridge for ``steps`` lockstep steps, the controller with
    ``ccc.form`` = ``form``; returns the bridge node, the first steps + 1 joint errors (n, 2),
    contour errors (n,) and state stamps.

    ``late_answers``: the bridge offers every state again on every cycle, and every command
    reaches it a second time (republished as it was sent: the controller's answer to a
    resent state, arriving late)."""
    node_kwargs, spin_until = helpers.node_kwargs, helpers.spin_until
    from lifecycle_msgs.msg import State
    from rclpy.lifecycle import TransitionCallbackReturn
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from contour_control.nodes import ros_common as rc
    from contour_control.nodes.controller_node import ControllerNode
    from contour_control.nodes.planner_node import PlannerNode
    from hardware_bridge.bridge_node import BridgeNode

    planner = PlannerNode(**node_kwargs(context))
    controller = ControllerNode(**node_kwargs(context, use_sim_time=True,
                                              **{"ccc.form": form}))
    bridge = BridgeNode(**node_kwargs(context))  # sim, lockstep: the file's section
    for node in (planner, controller, bridge):
        executor.add_node(node)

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

    if late_answers:
        # the copies go out through the controller's own publisher: a second publisher on
        # the command topic would be a second command source, which trips the bridge
        echo = controller.command_pub

        def answer_again(msg: Any) -> None:
            if any(d.label == "echo" for d in msg.layout.dim):
                return  # our own copy
            msg.layout.dim.append(MultiArrayDimension(label="echo", size=1, stride=1))
            echo.publish(msg)

        probe.create_subscription(Float64MultiArray, "/effort_controller/commands",
                                  answer_again, 100)

    assert spin_until(executor, lambda: controller.core.reference is not None, 10.0)
    assert bridge.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert bridge.trigger_activate() == TransitionCallbackReturn.SUCCESS
    assert bridge._state_machine.current_state[0] == State.PRIMARY_STATE_ACTIVE
    if late_answers:
        bridge.sequencer.resend_s = 0.0  # every cycle without a new command offers it again
    assert spin_until(executor, lambda: bridge.sequencer.counters.steps >= steps, 90.0)
    spin_until(executor, lambda: min(len(tracking), len(contour)) > steps, 5.0)
    assert bridge.sequencer.counters.watchdog_trips == 0
    assert bridge.bridge.fault is None

    n = steps + 1
    assert len(tracking) >= n and len(contour) >= n
    # the monitoring messages lead with the stamp and the step (TIME_FIELDS)
    return bridge, np.array(tracking[:n])[:, 2:4], np.array(contour[:n])[:, 2], states


@pytest.mark.parametrize("form", CCC_FORMS)
def test_lockstep_reproduces_contour_sim(ros_executor: Any, rclpy_context: Any,
                                         ros_helpers: Any, form: str) -> None:
    if form != FILE_FORM:  # each form is a run of its own
        assert np.abs(contour_sim_run(form).result.contour_error[500:]
                      - contour_sim_run().result.contour_error[500:]).max() > 1e-6
    _, e, eps, states = _lockstep_run(ros_executor, rclpy_context, ros_helpers, STEPS, False,
                                      form)
    n = STEPS + 1
    ref = contour_sim_run(form).result
    np.testing.assert_allclose(e, ref.joint_error[:n], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(eps, ref.contour_error[:n], rtol=1e-9, atol=1e-12)
    rms_e = np.sqrt(np.mean(e**2, axis=0))
    rms_eps = math.sqrt(float(np.mean(eps**2)))
    m = contour_sim_run(form).metrics
    assert rms_e == pytest.approx(m.rms_joint_error_rad, rel=1e-9)
    assert rms_eps == pytest.approx(m.rms_contour_error_m, rel=1e-9)
    # /clock-stamped states on the 1 ms grid
    assert states and all(abs(t * 1000.0 - round(t * 1000.0)) < 1e-6 for t in states)


def test_lockstep_is_exact_when_every_state_is_offered_again(
        ros_executor: Any, rclpy_context: Any, ros_helpers: Any) -> None:
    steps = 400
    bridge, e, eps, _ = _lockstep_run(ros_executor, rclpy_context, ros_helpers, steps, True)
    counters = bridge.sequencer.counters
    assert counters.resends > 0, "no state was offered twice: the test tests nothing"
    assert counters.stale_commands > 0, "no late answer to a resent state reached the bridge"
    n = steps + 1
    ref = contour_sim_run().result
    np.testing.assert_allclose(e, ref.joint_error[:n], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(eps, ref.contour_error[:n], rtol=1e-9, atol=1e-12)
