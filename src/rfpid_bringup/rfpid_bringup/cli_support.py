"""What every ``rfpid`` subcommand shares: exit statuses, the one-line-error parser, the flight summary.

It imports nothing of the CLI's own modules, so ``cli``, ``cli_bags``,
``cli_analyze`` and ``launcher`` all import it without a circle.
"""

from __future__ import annotations

import argparse

EXIT_BAD_INPUT = 2
EXIT_FLIGHT_FAILED = 1


class Parser(argparse.ArgumentParser):
    """argparse that exits 2 with one line (its default), plus the usage hint."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def print_summary(summary: dict) -> None:
    print(f"case {summary['case']}, controller {summary['controller']}, seed {summary['seed']}: "
          f"{summary['sim_duration_s']:.2f} s simulated, status: {summary['status']}")
    if summary["status"] != "ok":
        return
    rx, ry, rz = summary["rmse_xyz_m"]
    rows = [
        ("reference path length", f"{summary['reference_length_m']:.3f} m"),
        ("flown path length", f"{summary['flown_length_m']:.3f} m"),
        ("length ratio (flown/ref)", f"{summary['length_ratio']:.4f}"),
        ("position RMSE 3-D", f"{summary['rmse_m']:.4f} m"),
        ("position RMSE x / y / z", f"{rx:.4f} / {ry:.4f} / {rz:.4f} m"),
        ("max position error", f"{summary['max_error_m']:.4f} m"),
    ]
    for name, (lo, hi) in summary["attitude_error_range_rad"].items():
        rows.append((f"{name} error range", f"[{lo:+.3f}, {hi:+.3f}] rad"))
    rows += [
        ("control effort (RMS rotor cmd - hover)", f"{summary['control_effort_rms_radps']:.2f} rad/s"),
        ("time at saturation", f"{summary['saturation_time_s']:.3f} s"),
    ]
    if summary.get("min_obstacle_distance_m") is not None:
        rows.append(("closest approach to an obstacle", f"{summary['min_obstacle_distance_m']:.3f} m"))
    width = max(len(n) for n, _ in rows)
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")
