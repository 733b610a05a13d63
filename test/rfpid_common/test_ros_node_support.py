"""The subscription sweep (``take_pending``, ``SubscriptionSweep``): what waits in a reader is taken
and handled whatever the executor did. Over real DDS, in an isolated domain, in this process."""

from __future__ import annotations

import time

import pytest
import rclpy
from ros_graph import isolated_domain
from std_msgs.msg import UInt64

from rfpid_common.ros_node_support import RELIABLE, SubscriptionSweep, take_pending

pytestmark = pytest.mark.graph


def _matched(pub, timeout_s: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    return pub.get_subscription_count() >= 1


def _acknowledged(pub, timeout_s: float = 30.0) -> bool:
    return pub.wait_for_all_acked(rclpy.duration.Duration(seconds=timeout_s))


def test_take_pending_takes_every_waiting_message_of_every_subscription_without_an_executor():
    with isolated_domain():
        context = rclpy.Context()
        rclpy.init(context=context)
        try:
            talker = rclpy.create_node("talker", context=context)
            listener = rclpy.create_node("listener", context=context)
            got = {"a": [], "b": []}
            for name in got:
                listener.create_subscription(UInt64, name, got[name].append, RELIABLE, raw=True)
            pubs = {name: talker.create_publisher(UInt64, name, RELIABLE) for name in got}
            assert all(_matched(p) for p in pubs.values())
            for k in range(7):
                pubs["a"].publish(UInt64(data=k))
            for k in range(3):
                pubs["b"].publish(UInt64(data=100 + k))
            assert all(_acknowledged(p) for p in pubs.values())   # every sample is in the reader
            # No executor ever ran: the sweep alone takes all of them, raw, in order, and only once.
            assert take_pending(listener) == 10
            assert [int.from_bytes(raw[4:12], "little") for raw in got["a"]] == list(range(7))
            assert [int.from_bytes(raw[4:12], "little") for raw in got["b"]] == [100, 101, 102]
            assert take_pending(listener) == 0
            # Rate-limited: a second call within the period takes nothing, even with a message waiting.
            sweep = SubscriptionSweep(period_s=3600.0)
            pubs["a"].publish(UInt64(data=7))
            assert _acknowledged(pubs["a"])
            assert sweep([listener]) == 1 and sweep.taken == 1
            pubs["a"].publish(UInt64(data=8))
            assert _acknowledged(pubs["a"])
            assert sweep([listener]) == 0 and len(got["a"]) == 8
            assert take_pending(listener) == 1 and len(got["a"]) == 9
            talker.destroy_node()
            listener.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
