"""Recorder throughput: Odometry messages per second recorded into MCAP, and how many were lost.

    PYTHONPATH=src/rfpid_sim:src/rfpid_bringup .venv/bin/python bench/bench_recorder.py [--duration 3] [--rate 0]

Two processes over real DDS in an isolated localhost domain: the recorder node
(``python -m rfpid_bringup.recorder_node``, topic /odom) and a publisher that,
once the recorder is ready and matched, publishes nav_msgs/Odometry (stamped
k * 4 ms, reliable, depth 100 like the graph) for ``--duration`` wall seconds,
as fast as it can (``--rate 0``) or paced at ``--rate`` messages per second.
The publisher then watches ``/recorder/recorded`` (published every 20 ms here)
until every message is in. Printed: published count and rate, messages in the
finished file (read back with bag_reader), loss, and the recorder's sustained
rate = messages recorded / (wall time from the first publish until the last
one was recorded), with its ratio to the publishing rate.
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rfpid_bringup.bag_reader import open_summary
from rfpid_bringup.process_supervisor import ros_args
from rfpid_bringup.ros_environment import isolated_ros_env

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
deadline = time.monotonic() + 60.0
while state["recorded"] < k and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.01)
done_s = time.monotonic() - t0
print(json.dumps({"published": k, "published_s": published_s, "recorded_seen": state["recorded"], "done_s": done_s}))
node.destroy_node()
rclpy.shutdown()
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0, help="publishing time in wall seconds (default 3)")
    ap.add_argument("--rate", type=float, default=0.0, help="messages per second; 0 = as fast as possible")
    args = ap.parse_args()
    env = isolated_ros_env()
    env["PYTHONPATH"] = os.pathsep.join(sys.path)  # children import what this process imports
    with tempfile.TemporaryDirectory() as tmp:
        output = Path(tmp) / "bench.mcap"
        params = {"output": str(output), "topics": ["/odom"], "stats_interval_s": 0.02}
        recorder = subprocess.Popen([sys.executable, "-m", "rfpid_bringup.recorder_node", *ros_args(params=params)],
                                    env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            out = subprocess.run([sys.executable, "-c", PUBLISHER, str(args.duration), str(args.rate)],
                                 env=env, capture_output=True, text=True, timeout=120)
        finally:
            recorder.send_signal(signal.SIGINT)
            _, err = recorder.communicate(timeout=30)
        if out.returncode != 0 or recorder.returncode != 0:
            sys.exit(f"bench failed:\n{out.stderr}\n{err}")
        result = json.loads(out.stdout.strip().splitlines()[-1])
        in_file = open_summary(output).topics.get("/odom")
        recorded = in_file.message_count if in_file else 0
    published = result["published"]
    pub_rate = published / result["published_s"]
    complete = result["recorded_seen"] >= published
    rec_rate = recorded / result["done_s"]
    print(f"published {published} Odometry in {result['published_s']:.2f} s ({pub_rate:.0f} msg/s); "
          f"recorded {recorded} in the file, lost {published - recorded}")
    if complete:
        print(f"recorder sustained {rec_rate:.0f} msg/s without loss "
              f"= {rec_rate / pub_rate:.2f} x the publishing rate")
    else:
        print(f"recorder did not catch up within 60 s (saw {result['recorded_seen']} of {published})")


if __name__ == "__main__":
    main()
