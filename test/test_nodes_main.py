"""rc.run_node, the main of every node executable: exit codes, the finish hook, and a
Ctrl-C shutdown that races the executor (no traceback, exit 0)."""

from __future__ import annotations

import signal
from typing import Any

import pytest


@pytest.fixture
def run_node() -> Any:
    """rc.run_node in this process; it leaves SIGINT and SIGTERM ignored (to the end of a
    node's process), so the test's own handlers are put back."""
    import rclpy

    from contour_control.nodes import ros_common as rc

    previous = {sig: signal.getsignal(sig) for sig in rc.StopSignals.SIGNALS}
    yield rc.run_node
    if rclpy.ok():
        rclpy.shutdown()
    for sig, handler in previous.items():
        signal.signal(sig, handler)


def test_config_error_exits_2_and_a_failed_start_1_and_finish_runs(run_node: Any) -> None:
    from rclpy.node import Node

    from contour_control.params import ConfigError

    def bad(sources: Any) -> Node:
        raise ConfigError("file.yaml", "arm.gravity_mps2", "expected a number")

    assert run_node(bad, "bad_node", []) == 2
    finished: list[str] = []
    code = run_node(lambda sources: Node("refusing_node"), "refusing_node", [],
                    start=lambda node: False, finish=lambda node: finished.append(node.get_name()))
    assert code == 1 and finished == ["refusing_node"]


def test_a_node_ends_its_run_with_the_code_it_requests(run_node: Any) -> None:
    from rclpy.node import Node

    finished: list[bool] = []

    def quitting(sources: Any) -> Node:
        node = Node("quitting_node")

        def tick() -> None:
            node.requested_exit = 1  # type: ignore[attr-defined]

        node.create_timer(0.01, tick)
        return node

    assert run_node(quitting, "quitting_node", [], finish=lambda n: finished.append(True)) == 1
    assert finished == [True]


@pytest.mark.parametrize(("content", "words"), [
    (b"controller_node:\n  ros__parameters: [unclosed\n", "invalid YAML"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe", "not UTF-8"),
    (None, "cannot read"),
])
def test_an_unreadable_parameter_file_exits_2_naming_it(run_node: Any, tmp_path: Any,
                                                        content: bytes | None, words: str,
                                                        capfd: Any) -> None:
    """rcl would raise an RCLError traceback on these; the file is read by us first."""
    from rclpy.node import Node

    target = tmp_path / "params.yaml"
    if content is not None:
        target.write_bytes(content)
    built: list[bool] = []
    code = run_node(lambda sources: built.append(True) or Node("never_node"), "never_node",
                    ["prog", "--ros-args", "--params-file", str(target)])
    err = capfd.readouterr().err
    assert code == 2 and not built
    assert str(target) in err and words in err and "Traceback" not in err


def test_a_shutdown_racing_the_wait_set_is_a_clean_exit(run_node: Any) -> None:
    """What rclpy raises when SIGINT's shutdown lands between the executor's context check
    and its wait-set creation (seen as a bridge_node traceback on Ctrl-C)."""
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.node import Node

    finished: list[bool] = []

    def racing_shutdown(sources: Any) -> Node:
        node = Node("racing_node")

        def tick() -> None:
            rclpy.shutdown()
            raise _rclpy.RCLError("failed to initialize wait set: the given context is not "
                                  "valid, either rcl_init() was not called or rcl_shutdown() "
                                  "was called.")

        node.create_timer(0.01, tick)
        return node

    assert run_node(racing_shutdown, "racing_node", [],
                    finish=lambda node: finished.append(True)) == 0
    assert finished == [True]


def test_an_rcl_error_while_running_is_not_swallowed(run_node: Any) -> None:
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.node import Node

    def failing(sources: Any) -> Node:
        node = Node("failing_node")

        def tick() -> None:
            raise _rclpy.RCLError("a real middleware error")

        node.create_timer(0.01, tick)
        return node

    with pytest.raises(_rclpy.RCLError, match="real middleware"):
        run_node(failing, "failing_node", [])
