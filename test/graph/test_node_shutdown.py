"""Every node started alone ends on SIGINT (Ctrl-C), SIGTERM and SIGHUP with exit 0 and no traceback;
the plant publishes its last status before its context shuts down."""

from __future__ import annotations

import json
import signal
import subprocess

import pytest
from ros_graph import PARAMS_FILES, Probe, isolated_domain

from rfpid_bringup.graph_description import EXECUTABLES
from rfpid_bringup.process_supervisor import ros_args
from rfpid_common.ros_node_support import LATCHED

pytestmark = pytest.mark.graph

PY = __import__("sys").executable


def node_command(name: str, tmp_path) -> list[str]:
    if name == "recorder":
        return [PY, "-m", EXECUTABLES[name].module, *ros_args(params={"output": str(tmp_path / "run.mcap")})]
    return [PY, "-m", EXECUTABLES[name].module, *ros_args(params_files=PARAMS_FILES)]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=["SIGINT", "SIGTERM", "SIGHUP"])
@pytest.mark.parametrize("name", sorted(EXECUTABLES))
def test_a_node_alone_ends_cleanly_on_a_signal(name, sig, tmp_path):
    from std_msgs.msg import String

    with isolated_domain() as env:
        probe = Probe()
        statuses: list[dict] = []
        probe.node.create_subscription(String, "/plant/status", lambda m: statuses.append(json.loads(m.data)), LATCHED)
        proc = subprocess.Popen(node_command(name, tmp_path), env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        try:
            probe.spin_until(lambda: name in probe.node.get_node_names() or proc.poll() is not None, 30.0,
                             f"node {name} in the graph")
            assert proc.poll() is None, proc.communicate()
            if name == "plant":
                probe.spin_until(lambda: statuses, 10.0, "the plant's first status")
                before = len(statuses)
            proc.send_signal(sig)
            out, err = proc.communicate(timeout=20)
            if name == "plant":
                probe.spin_until(lambda: len(statuses) > before, 30.0, "the plant's last status")
                assert statuses[-1]["state"] == "running" and statuses[-1]["tick"] == 0
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
            probe.close()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "RCLError" not in err, err
