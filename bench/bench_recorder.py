"""Recorder throughput: Odometry messages per second recorded into MCAP, and how many were lost.

    .venv/bin/python bench/bench_recorder.py [--duration 3] [--rates ...]

Two processes over real DDS in an isolated localhost domain: the recorder node
(``python -m rfpid_recording.recorder_node``, topic /odom) and a publisher that,
once the recorder is ready and matched, publishes nav_msgs/Odometry (stamped
k * 4 ms, reliable, depth 100 like the graph) for ``--duration`` wall seconds,
paced at a target rate, or as fast as it can (rate 0); the sweep tries the
``--rates`` in order and stops at the first run that loses a message.
The publisher then watches ``/recorder/recorded`` (published every 20 ms here)
until every message is in (or the count stays still for 1 s). Printed: published count and rate, messages in the
finished file (read back with bag_reader), loss, and the recorder's sustained
rate = messages recorded / (wall time from the first publish until the last
one was recorded), with its ratio to the publishing rate, for the fastest
run without loss.
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from rfpid_bringup.process_supervisor import ros_args
from rfpid_bringup.ros_environment import isolated_ros_env
from rfpid_recording.bag_reader import open_summary

PUBLISHER = r"""
import json, sys, time
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from nav_msgs.msg import Odometry
from std_msgs.msg import Bool, UInt64

duration, rate = float(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node("bench_publisher")
latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
state = {"ready": False, "recorded": 0}
node.create_subscription(Bool, "/recorder/ready", lambda m: state.update(ready=m.data), latched)
node.create_subscription(UInt64, "/recorder/recorded", lambda m: state.update(recorded=m.data), latched)
pub = node.create_publisher(Odometry, "/odom", 100)
deadline = time.monotonic() + 30.0
while (not state["ready"] or pub.get_subscription_count() == 0) and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.05)
msg = Odometry()
msg.header.frame_id, msg.child_frame_id = "map", "base_link"
msg.pose.pose.orientation.w = 1.0
k = 0
t0 = time.monotonic()
end = t0 + duration
now = t0
while now < end:
    t = k * 4_000_000
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
    msg.pose.pose.position.x = float(k)
    pub.publish(msg)
    k += 1
    now = time.monotonic()
    if rate > 0:
        wait = t0 + k / rate - now
        if wait > 0:
            time.sleep(wait)
published_s = time.monotonic() - t0
last, changed = -1, time.monotonic()
while state["recorded"] < k and time.monotonic() - changed < 1.0:  # a count still for 1 s: lost ones
    rclpy.spin_once(node, timeout_sec=0.01)
    if state["recorded"] != last:
        last, changed = state["recorded"], time.monotonic()
done_s = time.monotonic() - t0
print(json.dumps({"published": k, "published_s": published_s, "recorded_seen": state["recorded"], "done_s": done_s}))
node.destroy_node()
rclpy.shutdown()
"""


def run_once(env: dict, duration_s: float, rate: float) -> dict:
    """One recorder + publisher run; returns the counts and times (see the module docstring)."""
    with tempfile.TemporaryDirectory() as tmp:
        output = Path(tmp) / "bench.mcap"
        params = {"output": str(output), "topics": ["/odom"], "stats_interval_s": 0.02}
        recorder = subprocess.Popen([sys.executable, "-m", "rfpid_recording.recorder_node", *ros_args(params=params)],
                                    env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            out = subprocess.run([sys.executable, "-c", PUBLISHER, str(duration_s), str(rate)],
                                 env=env, capture_output=True, text=True, timeout=120)
        finally:
            recorder.send_signal(signal.SIGINT)
            _, err = recorder.communicate(timeout=30)
        if out.returncode != 0 or recorder.returncode != 0:
            sys.exit(f"bench failed:\n{out.stderr}\n{err}")
        result = json.loads(out.stdout.strip().splitlines()[-1])
        in_file = open_summary(output).topics.get("/odom")
    result["recorded"] = in_file.message_count if in_file else 0
    result["published_rate"] = result["published"] / result["published_s"]
    result["recorded_rate"] = result["recorded"] / result["done_s"]
    result["lost"] = result["published"] - result["recorded"]
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0, help="publishing time per run, wall seconds (default 3)")
    ap.add_argument("--rates", type=float, nargs="+", default=[5000.0, 10000.0, 15000.0, 20000.0, 0.0],
                    help="publishing rates to try in order, msg/s, 0 = as fast as possible; "
                         "the sweep stops at the first run that loses messages")
    args = ap.parse_args()
    env = isolated_ros_env()
    env["PYTHONPATH"] = os.pathsep.join(sys.path)  # children import what this process imports
    best = None
    for rate in args.rates:
        r = run_once(env, args.duration, rate)
        target = "max" if rate <= 0 else f"{rate:.0f}"
        print(f"target {target:>5} msg/s: published {r['published']} in {r['published_s']:.2f} s "
              f"({r['published_rate']:.0f} msg/s), recorded {r['recorded']}, lost {r['lost']}"
              + (f", recorder sustained {r['recorded_rate']:.0f} msg/s" if r["lost"] == 0 else ""))
        if r["lost"]:
            break
        best = r
    if best is None:
        print("recorder lost messages at every rate tried")
    else:
        print(f"recorder sustained throughput without loss: {best['recorded_rate']:.0f} Odometry msg/s "
              f"(ratio recorded/published rate {best['recorded_rate'] / best['published_rate']:.2f})")


if __name__ == "__main__":
    main()
