"""Helpers for graph tests: an isolated DDS domain, node processes, and a probe node in this process."""

from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import yaml
from repo_paths import CONFIG_DIR

from rfpid_bringup.graph_description import EXECUTABLES
from rfpid_bringup.process_supervisor import ProcessGroup, ros_args
from rfpid_bringup.ros_environment import isolated_ros_env, pick_domain_id
from rfpid_common.config_files import PARAMETER_FILES

PARAMS_FILES = [str(CONFIG_DIR / f) for f in PARAMETER_FILES]


@contextmanager
def isolated_domain():
    """Set this process's ROS environment to a fresh isolated domain; yield the child env."""
    env = isolated_ros_env(pick_domain_id())
    saved = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION")}
    for k in saved:
        os.environ[k] = env[k]
    try:
        yield env
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def node_argv(name: str, params: dict | None, tmp_path: Path) -> list[str]:
    """A node on config/*.yaml plus ``params`` in a file of its own, last (a node-specific entry
    beats ``-p``, which rcl files under ``/**``)."""
    files = list(PARAMS_FILES)
    if params:
        extra = tmp_path / f"{name}.test_params.yaml"
        extra.write_text(yaml.safe_dump({name: {"ros__parameters": params}}))
        files.append(str(extra))
    return [sys.executable, "-m", EXECUTABLES[name].module, *ros_args(params_files=files)]


class Probe:
    """An rclpy node in its own context, spun on demand."""

    def __init__(self, name: str = "probe"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, done, timeout_s: float = 20.0, what: str = "condition") -> None:
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what}")
            self.executor.spin_once(timeout_sec=0.05)

    def spin_until_matched(self, publishers=(), subscriptions=(), timeout_s: float = 30.0,
                           what: str = "endpoints matched") -> None:
        """Spin until every publisher of ours has matched a subscription and every subscription of
        ours has matched a publisher: DDS endpoint matching as this process sees it, not merely
        the node or topic showing up in the graph (``count_publishers``). A reliable writer of
        ours keeps each sample until every matched reader has it, so what we publish after this
        arrives, without a sleep."""
        self.spin_until(lambda: all(p.get_subscription_count() > 0 for p in publishers)
                        and all(s.get_publisher_count() > 0 for s in subscriptions), timeout_s, what)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


@contextmanager
def nodes(tmp_path, *specs):
    """Start ``(name, params)`` node processes in an isolated domain; yield (group, probe)."""
    with isolated_domain() as env:
        probe = Probe()
        try:
            with ProcessGroup(tmp_path / "logs", env=env) as group:
                for name, params in specs:
                    group.start(name, node_argv(name, params, tmp_path))
                yield group, probe
        finally:
            probe.close()
