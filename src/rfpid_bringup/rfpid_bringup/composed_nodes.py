"""``rfpid launch --composed``: the vehicles' nodes as objects of the launcher's process.

The ROS 2 composition pattern, for machines without ``rclcpp_components``: every node of
:mod:`rfpid_bringup.graph_description` (but the recorder, which stays an observer in its own
process and never gates the lockstep) is built here, on the launcher's context (one DDS
participant, so messages between them are delivered inside the process) and added to its
one executor, beside the flight monitors. Each node gets what its process would get on the
command line: its parameters file and namespace as node-specific ``--ros-args``, so it has
the same name, topics, parameters and services. docs/architecture.md, "Composed graph",
says why and what it costs: in one process the lockstep hops need no process switch, but the
vehicles share one core.

A node that refuses to start, or raises in a callback, fails the launch with its name
(:class:`ComposedNodeError`); its traceback goes into the launch's log folder.
"""

from __future__ import annotations

import importlib
import traceback
from pathlib import Path

from rfpid_bringup.graph_description import GraphNode
from rfpid_bringup.process_supervisor import ros_args


class ComposedNodeError(Exception):
    """A composed node could not start, or raised: one line, plus the traceback's file."""

    def __init__(self, message: str, detail: str = ""):
        super().__init__(message)
        self.detail = detail


class ComposedNodes:
    """The nodes built in this process, in start order; :meth:`close` ends them in reverse."""

    def __init__(self, context, executor, log_dir: Path):
        self.context, self.executor, self.log_dir = context, executor, Path(log_dir)
        self.nodes: dict[str, object] = {}   # process name (``plant``, ``uav2.plant``) → node

    def add(self, graph_node: GraphNode, params_file: Path) -> None:
        executable = graph_node.executable
        node_class = getattr(importlib.import_module(executable.module), executable.node_class)
        cli_args = ros_args(params_files=[str(params_file)], namespace=graph_node.namespace or None)
        try:
            node = node_class(None, context=self.context, cli_args=cli_args, use_global_arguments=False)
        except Exception as err:  # noqa: BLE001 - a refusal (StartupError, ConfigError) or a bug: name the node
            raise self.failure(graph_node.process_name, "did not start", err) from None
        self.executor.add_node(node)
        self.nodes[graph_node.process_name] = node

    def failure(self, name: str, what: str, err: BaseException) -> ComposedNodeError:
        """The error of node ``name`` (``what`` happened); its traceback is written to
        ``<log_dir>/<name>.log``, as a node process's output would be."""
        log = self.log_dir / f"{name}.log"
        log.write_text("".join(traceback.format_exception(err)))
        return ComposedNodeError(f"node '{name}' {what}: {type(err).__name__}: {err}", f"traceback in {log}")

    def node_of(self, err: BaseException) -> str:
        """The composed node whose method raised ``err`` (the innermost ``self`` of its traceback
        that is one of them), else ``"of the composed graph"``."""
        names = {id(node): name for name, node in self.nodes.items()}
        for frame, _ in reversed(list(traceback.walk_tb(err.__traceback__))):
            name = names.get(id(frame.f_locals.get("self")))
            if name is not None:
                return name
        return "of the composed graph"

    def close(self) -> None:
        """Each node's ``close()`` (its last status) while the context is up, then destroy it."""
        for name, node in reversed(list(self.nodes.items())):
            close = getattr(node, "close", None)
            try:
                if close is not None:
                    close()
            finally:
                self.executor.remove_node(node)
                node.destroy_node()
        self.nodes.clear()
