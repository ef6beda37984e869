"""The nodes as processes meet their ends: real SIGINT/SIGTERM, a real lifecycle
``deactivate`` through the service, a bridge that cannot start, a missing module, a composed
loop whose backend fails. Each must end safe, say why, and exit with the right status."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import pytest
from test_nodes_processes import SIM_1KHZ, _script, _start, _stop

REPO = Path(__file__).resolve().parents[1]
RIG = REPO / "config" / "experiment.yaml"


@pytest.mark.parametrize(("sig", "executor"), [(signal.SIGINT, "single_threaded"),
                                               (signal.SIGTERM, "single_threaded"),
                                               (signal.SIGINT, "events")])
def test_controller_sends_zero_torque_on_a_signal_before_it_goes(
        rclpy_context: Any, ros_executor: Any, ros_subprocess_env: dict[str, str],
        ros_helpers: Any, sig: int, executor: str) -> None:
    """A ros2_control effort controller behind the topic holds the last command: the node's
    last message must be a zero command, sent while the middleware is still up."""
    import rclpy
    from std_msgs.msg import Float64MultiArray

    from contour_control.nodes import ros_common as rc

    probe = rclpy.create_node("zero_probe", context=rclpy_context)
    ros_executor.add_node(probe)
    commands: list[list[float]] = []
    probe.create_subscription(Float64MultiArray, "/effort_controller/commands",
                              lambda m: commands.append(list(m.data)), rc.COMMAND_QOS)
    proc = _start("controller_node", ros_subprocess_env, "-p", f"loop.executor:={executor}")
    try:
        matched = ros_helpers.spin_until(
            ros_executor, lambda: probe.count_publishers("/effort_controller/commands") > 0,
            30.0)
        assert matched, "the controller's command publisher never appeared"
        ros_helpers.spin_until(ros_executor, lambda: False, 0.5)  # discovery both ways
        proc.send_signal(sig)
        code = proc.wait(20)
        assert ros_helpers.spin_until(ros_executor, lambda: bool(commands), 5.0), \
            "no zero command before the controller exited"
    finally:
        log = _stop(proc)
    assert commands[-1] == [0.0, 0.0]
    assert code == 0, log
    assert f"{signal.Signals(sig).name}: shutting down" in log and "Traceback" not in log


def _signal_until_gone(proc: subprocess.Popen, sig: int, timeout_s: float = 20.0) -> int:
    """Send ``sig`` every 2 ms until the process is gone (or ``timeout_s`` has passed), as a
    user hammering Ctrl-C; returns how many were sent."""
    signals = 0
    deadline = time.monotonic() + timeout_s
    while proc.poll() is None and time.monotonic() < deadline:
        proc.send_signal(sig)
        signals += 1
        time.sleep(0.002)
    return signals


@pytest.mark.parametrize(("name", "topic", "pre"), [
    ("bridge_node", "/joint_states", ("--autostart",)),
    ("controller_node", "/effort_controller/commands", ()),
])
def test_a_ctrl_c_typed_again_while_the_node_stops_is_still_a_clean_exit(
        rclpy_context: Any, ros_executor: Any, ros_subprocess_env: dict[str, str],
        ros_helpers: Any, name: str, topic: str, pre: tuple[str, ...]) -> None:
    """Under ``ros2 launch`` a Ctrl-C reaches each node twice (from the terminal and from
    launch), and users type it again: SIGINT every 2 ms until the node is gone. It stops
    once, as on one signal: exit 0, no traceback (a signal after Python's own handler was
    back gave exit -2, "process has died" in launch, and at times a KeyboardInterrupt
    traceback from the interpreter's exit)."""
    import rclpy

    probe = rclpy.create_node("double_sigint_probe", context=rclpy_context)
    ros_executor.add_node(probe)
    proc = _start(name, ros_subprocess_env, pre=pre)
    try:
        assert ros_helpers.spin_until(ros_executor, lambda: probe.count_publishers(topic) > 0,
                                      30.0), f"{name} never published on {topic}"
        ros_helpers.spin_until(ros_executor, lambda: False, 0.5)
        signals = _signal_until_gone(proc, signal.SIGINT)
        code = proc.wait(10)
    finally:
        log = _stop(proc)
    assert signals > 1, log
    assert code == 0, log
    assert "Traceback" not in log and "KeyboardInterrupt" not in log, log
    assert log.count("SIGINT: shutting down") == 1, log


@pytest.mark.parametrize(("sig", "storm"), [(signal.SIGINT, False), (signal.SIGTERM, False),
                                           (signal.SIGINT, True)])
def test_the_motion_card_is_left_disabled_when_the_bridge_is_stopped_by_a_signal(
        ros_subprocess_env: dict[str, str], sig: int, storm: bool) -> None:
    """bridge_node on the serial backend (the rig file), its motion card simulated in this
    process behind a pseudo-terminal, as independent of the node as a real card. The card's
    own watchdog is set to its longest (65.5 s), so only the bridge can disable it in the
    test's time. A signal, or SIGINT every 2 ms until the node is gone, ends the node with
    the card disabled (no torque), exit 0."""
    from contour_control.params import load_bridge_file
    from hardware_bridge.simulators.motion_card import MotionCardSimulator

    config = load_bridge_file(RIG, "serial")
    card = MotionCardSimulator(config).start()
    cmd = [_script("bridge_node"), "--autostart", "--ros-args", "--params-file", str(RIG),
           "-p", "bridge_node:backend.type:=serial",
           "-p", f"bridge_node:backend.serial.port:={card.port_name}",
           "-p", "bridge_node:backend.serial.card_watchdog_ms:=65535"]
    proc = subprocess.Popen(cmd, env=ros_subprocess_env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 30.0
        while not (card.rig.enabled and card.frames_received > 100) \
                and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert card.rig.enabled, "the bridge never enabled the card"
        if storm:
            _signal_until_gone(proc, sig)
        else:
            proc.send_signal(sig)
        code = proc.wait(20)
        card_enabled = card.rig.enabled
    finally:
        log = _stop(proc)
        card.stop()
    assert not card_enabled, f"the card was left enabled\n{log}"
    assert code == 0, log
    assert "Traceback" not in log, log


class _LifecycleClient:
    """`ros2 lifecycle get/set /bridge_node` from one client node. A request whose answer
    does not come (Fast DDS can drop a service response sent before the client's reader is
    matched) is asked again; a transition is then judged by the state it left."""

    def __init__(self, context: Any, executor: Any) -> None:
        import rclpy
        from lifecycle_msgs.srv import ChangeState, GetState

        self.executor = executor
        self.node = rclpy.create_node("lifecycle_client", context=context)
        executor.add_node(self.node)
        self.get = self.node.create_client(GetState, "/bridge_node/get_state")
        self.change = self.node.create_client(ChangeState, "/bridge_node/change_state")

    def _call(self, client: Any, request: Any, attempts: int = 5) -> Any:
        """The answer, or None when ``attempts`` requests went unanswered."""
        assert client.wait_for_service(timeout_sec=20.0)
        for _ in range(attempts):
            future = client.call_async(request)
            self.executor.spin_until_future_complete(future, timeout_sec=5.0)
            if future.done():
                return future.result()
            client.remove_pending_request(future)
        return None

    def state(self) -> str:
        from lifecycle_msgs.srv import GetState

        answer = self._call(self.get, GetState.Request())
        assert answer is not None, "no answer from /bridge_node/get_state"
        return answer.current_state.label

    def set(self, transition: int, goal: str) -> bool:
        """Request ``transition`` once (asking again could fail as an invalid transition
        after a first one that worked); unanswered, it worked if the node is in ``goal``."""
        from lifecycle_msgs.srv import ChangeState

        request = ChangeState.Request()
        request.transition.id = transition
        answer = self._call(self.change, request, attempts=1)
        return bool(answer.success) if answer is not None else self.state() == goal


def test_a_deactivate_holds_and_is_logged(rclpy_context: Any, ros_executor: Any,
                                          ros_subprocess_env: dict[str, str],
                                          ros_helpers: Any) -> None:
    """The launch brings the bridge up with --autostart; `ros2 lifecycle set /bridge_node
    deactivate` then zeroes the torque and disables, and nothing activates it again."""
    from lifecycle_msgs.msg import Transition

    proc = _start("bridge_node", ros_subprocess_env, pre=("--autostart",))
    try:
        lifecycle = _LifecycleClient(rclpy_context, ros_executor)
        deadline = time.monotonic() + 30.0
        while lifecycle.state() != "active":
            assert time.monotonic() < deadline, "the bridge did not activate itself"
        assert lifecycle.set(Transition.TRANSITION_DEACTIVATE, "inactive")
        ros_helpers.spin_until(ros_executor, lambda: False, 1.0)
        assert lifecycle.state() == "inactive"
    finally:
        log = _stop(proc)
    assert "activated: actuators enabled at zero torque" in log
    assert "deactivated: zero torque, actuators disabled" in log
    assert log.count("activated: actuators enabled") == 1, log


def _run(cmd: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)


def test_a_bridge_that_cannot_start_exits_1_saying_why(
        ros_subprocess_env: dict[str, str]) -> None:
    """bridge:=can without a CAN interface: configure fails, the reason on the console, exit
    status 1 (the launch then ends non-zero: launch_plan.exit_verdict)."""
    out = _run([_script("bridge_node"), "--autostart", "--ros-args", "--params-file",
                str(RIG), "-p", "bridge_node:backend.can.channels:=[nocan0, nocan0]"],
               ros_subprocess_env)
    text = out.stdout + out.stderr
    assert out.returncode == 1, text
    assert "configure failed" in text and "nocan0" in text and "Traceback" not in text


def test_a_missing_module_is_named(tmp_path: Path, ros_subprocess_env: dict[str, str]) -> None:
    """Without pyserial the serial backend names the module and what to install."""
    blocker = tmp_path / "sitecustomize.py"
    blocker.write_text(textwrap.dedent("""
        import sys
        class _NoSerial:
            def find_spec(self, name, path=None, target=None):
                if name == "serial" or name.startswith("serial."):
                    raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        sys.meta_path.insert(0, _NoSerial())
    """))
    env = {**ros_subprocess_env, "PYTHONPATH": f"{tmp_path}{os.pathsep}"
           f"{ros_subprocess_env.get('PYTHONPATH', '')}"}
    out = _run([_script("bridge_node"), "--autostart", "--ros-args", "--params-file",
                str(RIG), "-p", "bridge_node:backend.type:=serial"], env)
    text = out.stdout + out.stderr
    assert out.returncode == 1, text
    assert "serial backend unavailable" in text and "'serial'" in text
    assert "install python3-serial" in text and "Traceback" not in text


def test_composed_whose_backend_cannot_start_exits_1_saying_why(
        ros_subprocess_env: dict[str, str]) -> None:
    """rig.launch.py bridge:=can composed:=true without CAN: no loop thread dies quietly;
    the node stops at start with the reason and status 1."""
    out = _run([_script("composed_node"), "--ros-args", "-p", f"config_file:={RIG}",
                "-p", "node.backend_type:=can"], ros_subprocess_env)
    text = out.stdout + out.stderr
    assert out.returncode == 1, text
    assert "could not start: can backend did not start" in text and "Traceback" not in text


def test_a_composed_loop_that_dies_ends_the_node_with_the_reason(
        rclpy_context: Any, ros_executor: Any, ros_helpers: Any) -> None:
    from rclpy.parameter import Parameter

    from contour_control.nodes.composed_node import ComposedNode

    node = ComposedNode(context=rclpy_context, parameter_overrides=[
        Parameter("config_file", value=str(SIM_1KHZ))])
    ros_executor.add_node(node)
    read = node.loop.bridge.read
    calls = [0]

    def failing_read() -> Any:
        calls[0] += 1
        if calls[0] > 50:
            raise RuntimeError("encoder cable pulled")
        return read()

    node.loop.bridge.read = failing_read  # type: ignore[method-assign]
    assert ros_helpers.spin_until(ros_executor, lambda: node.requested_exit is not None, 20.0)
    assert node.requested_exit == 1
    assert node.loop.error == "RuntimeError: encoder cable pulled"
    backend = node.loop.bridge.backend
    assert not backend.enabled and backend.rig.command_nm == (0.0, 0.0)


def test_a_watchdog_trip_is_logged_with_its_figure(ros_subprocess_env: dict[str, str]) -> None:
    """A free-running bridge whose only command source stops: the trip is on the console at
    ERROR, once, with the silence measured."""
    code = textwrap.dedent("""
        import rclpy, time
        from std_msgs.msg import Float64MultiArray
        from contour_control.nodes import ros_common as rc
        rclpy.init()
        n = rclpy.create_node("one_shot")
        pub = n.create_publisher(Float64MultiArray, "/effort_controller/commands",
                                 rc.COMMAND_QOS)
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            pub.publish(rc.multiarray(["joint1", "joint2"], (0.0, 0.0)))
            time.sleep(0.005)
        n.destroy_node(); rclpy.shutdown()
    """)
    bridge = _start("bridge_node", ros_subprocess_env, "-p", "bridge_node:backend.mode:=free_run",
                    pre=("--autostart",))
    try:
        sender = subprocess.run([sys.executable, "-c", code], env=ros_subprocess_env,
                                capture_output=True, text=True, timeout=60)
        assert sender.returncode == 0, sender.stderr
        time.sleep(1.0)  # the bridge's watchdog (50 ms) has long tripped by now
    finally:
        log = _stop(bridge)
    trips = [line for line in log.splitlines() if "fault latched" in line]
    assert len(trips) == 1, log
    assert "ERROR" in trips[0] and "watchdog: no command for 0.0" in trips[0]
