"""The Foxglove layout that ships as ``docs/foxglove_layout.json``, built with foxglove-sdk's layout types.

Left, a 3-D panel in ``map`` following the vehicle (every channel of the bridge's scene shown,
:mod:`rfpid_bringup.foxglove_bridge`); right, tabs of Plot panels on the bridge's named channels:
tracking error per axis, the position-PID gains in use, the RBF compensation with its Jacobian, and
the wind. ``python -m rfpid_bringup.foxglove_layout [--vehicle uav2] [-o FILE]`` writes it (for
vehicle ``uav2`` of ``--vehicles N``: its channels and frame); a test keeps the shipped file equal
to :func:`foxglove_layout`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import foxglove.layouts as fl

from rfpid_bringup.foxglove_bridge import CHANNELS, channel_topic
from rfpid_common.ros_interface import vehicle_frames


def _plot(title: str, paths: list[tuple[str, str]], y_label: str) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=value, label=label, timestamp_method="receiveTime") for value, label in paths],
        show_legend=True, legend_display="top", y_axis_label=y_label))


def foxglove_layout(namespace: str = "") -> dict:
    """The layout for the vehicle of ``namespace`` ("" with one vehicle, ``/uav2`` …), as JSON data."""
    def topic(name):
        return channel_topic(namespace, name)

    base = vehicle_frames(namespace).base
    scene = {topic(c.name): fl.BaseRendererSceneUpdateTopicSettings(visible=True)
             for c in CHANNELS if c.schema == "foxglove.SceneUpdate"}
    three_d = fl.ThreeDeePanel(title="3-D scene", config=fl.ThreeDeeConfig(
        follow_tf=base, fixed_frame="map", follow_mode="follow-position", topics=scene))
    axes = ("x", "y", "z")
    error = _plot("tracking error [m]", [(f"{topic('tracking_error')}.{a}", a) for a in (*axes, "norm")], "m")
    gains = [_plot(f"{k} per axis", [(f"{topic('gains')}.{a}.{k}", a) for a in axes], unit)
             for k, unit in (("kp", "1/s"), ("ki", "1/s^2"), ("kd", "-"))]
    rbf = _plot("RBF compensation and Jacobian", [(f"{topic('rbf')}.{a}.{k}", f"{a}.{k}") for a in axes
                                                  for k in ("kp1", "rbf_jacobian")], "-")
    fuzzy = _plot("fuzzy kp0 per axis", [(f"{topic('fuzzy')}.{a}.kp0", a) for a in axes], "1/s")
    wind = _plot("wind [m/s]", [(f"{topic('wind')}.{a}", a) for a in (*axes, "speed")], "m/s")

    def column(*panels):
        return fl.SplitContainer(direction="column", items=[fl.SplitItem(content=p) for p in panels])

    tabs = fl.TabContainer(tabs=[
        fl.TabItem(title="error and gains", content=column(error, *gains)),
        fl.TabItem(title="fuzzy and RBF", content=column(fuzzy, rbf)),
        fl.TabItem(title="wind", content=column(wind)),
    ])
    layout = fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=three_d), fl.SplitItem(proportion=2, content=tabs)]))
    return json.loads(layout.to_json())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rfpid_bringup.foxglove_layout",
                                     description="Write the Foxglove layout of one vehicle (JSON).")
    parser.add_argument("--vehicle", default="", metavar="NS",
                        help="vehicle namespace, e.g. uav2 (default: one vehicle)")
    parser.add_argument("-o", "--output", type=Path, default=None, help="file to write (default: stdout)")
    args = parser.parse_args(argv)
    namespace = f"/{args.vehicle.strip('/')}" if args.vehicle.strip("/") else ""
    text = json.dumps(foxglove_layout(namespace), indent=2) + "\n"
    if args.output is None:
        sys.stdout.write(text)
    else:
        args.output.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
