"""Unit tests of the launcher's own rules (its flights are tested in test/graph/)."""

from __future__ import annotations

from rfpid_bringup.launcher import launch_enclave, launch_started_ns, recording_short_of, yields_to


def test_a_recording_is_complete_once_every_topic_holds_its_floor():
    floor = {"/odom": 101, "/imu": 101, "/rotor_command": 101}
    assert recording_short_of(floor, {"/odom": 101, "/imu": 102, "/rotor_command": 101, "/clock": 5}) is None
    assert recording_short_of({}, {}) is None


def test_a_recording_short_on_one_topic_names_it_and_by_how_much():
    floor = {"/odom": 101, "/imu": 101, "/rotor_command": 101}
    held = {"/odom": 101, "/imu": 101, "/rotor_command": 100}
    assert recording_short_of(floor, held) == "/rotor_command: 100 of at least 101 messages"
    # A topic the recorder has not written at all counts as 0, whatever else it holds in excess.
    assert recording_short_of(floor, {"/odom": 500, "/imu": 500}) == "/rotor_command: 0 of at least 101 messages"


def test_a_launch_enclave_carries_its_start_and_others_are_no_launch():
    assert launch_enclave(4242, 123_456_789) == "/rfpid/launch_4242_123456789"
    assert launch_started_ns("/rfpid/launch_4242_123456789") == 123_456_789
    for other in ("/", "/rfpid/launch_", "/rfpid/launch_x_12", "/rfpid/launch_12_", "/mine/launch_1_2"):
        assert launch_started_ns(other) is None, other


def test_the_younger_of_two_launches_gives_way_and_anything_else_is_given_way_to():
    older, younger = launch_enclave(900, 1_000), launch_enclave(100, 2_000)
    assert yields_to(younger, older) and not yields_to(older, younger)
    # The same start (two hosts' clocks never meet here, but two pids can tie): the lower name wins.
    a, b = launch_enclave(1, 5_000), launch_enclave(2, 5_000)
    assert yields_to(b, a) and not yields_to(a, b)
    # A node that is not a launch's (a user's own, a tool's) is always given way to.
    assert yields_to(older, "/") and yields_to(older, "/their/enclave")
