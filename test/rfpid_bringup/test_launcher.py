"""Unit tests of the launcher's own rules (its flights are tested in test/graph/)."""

from __future__ import annotations

from rfpid_bringup.launcher import recording_short_of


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
