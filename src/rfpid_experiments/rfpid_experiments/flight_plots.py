"""PNG figures of recorded flights of one case, after the paper's Figs. 8–15 (matplotlib, Agg).

Each function takes the :class:`~rfpid_experiments.run_analysis.RecordedFlight` s
of one case (one or several controllers, one or several seeds each) and an
output path, draws, saves a PNG and returns its path (None when there is
nothing to draw):

* :func:`plot_routes` — 3-D view and top view of the reference and the flown
  routes (Figs. 8, 11, 14), with the urban obstacles as boxes when the
  recording has the ``obstacles`` topic;
* :func:`plot_axis_tracking` — x, y, z against time, reference and flown
  (Figs. 9, 12, 15), with the tracking error beside each axis;
* :func:`plot_euler_error` — roll, pitch, yaw tracking error (Figs. 10, 13),
  whole flight and, beside it, after the take-off window;
* :func:`plot_gains` — kp, ki, kd in use per axis over time, with the fuzzy
  outputs kp0, ki0, kd0 dotted where the recording has them;
* :func:`plot_telemetry` — the values a law names as telemetry (controller plug-ins), over time
* :func:`plot_rbf_state` — RBF compensation kp1, ki1, kd1, Jacobian estimate
  and identification error per axis, identifier resets marked.

Conventions kept across every figure: the reference is a dashed black line;
each controller has one colour (:func:`controller_colours`: PID blue, FPID
orange, RFPID green), all its seeds drawn in that colour; one legend per
figure, above the plots; every axis labelled with its unit. Figures are drawn
on :class:`matplotlib.figure.Figure` objects (no pyplot state), saved with
the Agg renderer.
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from rfpid_experiments.flight_metrics import EULER_NAMES, attitude_error_rad
from rfpid_experiments.run_analysis import ATTITUDE_SPLIT_S, GAIN_NAMES, RecordedFlight

KNOWN_COLOURS = {"pid": "#1f77b4", "fpid": "#ff7f0e", "rfpid": "#2ca02c"}
_SPARE_COLOURS = ("#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")
_CONTROLLER_ORDER = ("pid", "fpid", "rfpid")
REFERENCE_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.4}
DPI = 110
AXIS_LABELS = ("x", "y", "z")


def controller_order(names) -> list[str]:
    """PID, FPID, RFPID first, then any other controller in alphabetical order."""
    names = set(names)
    return [c for c in _CONTROLLER_ORDER if c in names] + sorted(names - set(_CONTROLLER_ORDER))


def controller_colours(names) -> dict[str, str]:
    """One colour per controller: fixed for pid/fpid/rfpid, spare colours in alphabetical order for others."""
    out = {c: KNOWN_COLOURS[c] for c in names if c in KNOWN_COLOURS}
    others = sorted(set(names) - set(KNOWN_COLOURS))
    for i, c in enumerate(others):
        out[c] = _SPARE_COLOURS[i % len(_SPARE_COLOURS)]
    return out


def display_name(controller: str) -> str:
    return controller.upper() if controller in KNOWN_COLOURS else controller


def _by_controller(flights: Sequence[RecordedFlight]) -> "OrderedDict[str, list[RecordedFlight]]":
    groups: OrderedDict[str, list[RecordedFlight]] = OrderedDict()
    for c in controller_order(f.controller for f in flights):
        groups[c] = sorted((f for f in flights if f.controller == c), key=lambda f: f.seed)
    return groups


def _legend_label(controller: str, runs: list[RecordedFlight]) -> str:
    if len(runs) == 1:
        return f"{display_name(controller)} (seed {runs[0].seed})"
    return f"{display_name(controller)} ({len(runs)} runs)"


def _line_style(runs: list[RecordedFlight]) -> dict:
    return {"linewidth": 1.3, "alpha": 1.0} if len(runs) == 1 else {"linewidth": 1.0, "alpha": 0.7}


def _legend(fig: Figure, flights: Sequence[RecordedFlight], reference: bool = True, extra=()) -> None:
    colours = controller_colours({f.controller for f in flights})
    handles = [Line2D([], [], label="reference", **REFERENCE_STYLE)] if reference else []
    for c, runs in _by_controller(flights).items():
        handles.append(Line2D([], [], color=colours[c], linewidth=2.0, label=_legend_label(c, runs)))
    handles.extend(extra)
    fig.legend(handles=handles, loc="upper center", ncol=min(len(handles), 7), frameon=False,
               bbox_to_anchor=(0.5, 0.965), fontsize=9)


def _title(fig: Figure, flights: Sequence[RecordedFlight], what: str) -> None:
    fig.suptitle(f"{flights[0].case}: {what}", fontsize=12, y=0.995)


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path


def _box_faces(lo, hi):
    """The 6 faces of an axis-aligned box, as (4, 3) corner lists."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    c = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    quads = [(0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    return [c[list(q)] for q in quads]


def plot_routes(flights: Sequence[RecordedFlight], path: str | Path) -> Path:
    """3-D view and top view (x–y) of the reference and each flown route (Figs. 8, 11, 14)."""
    fig = Figure(figsize=(12.5, 6.0), layout="constrained")
    fig.get_layout_engine().set(rect=(0, 0, 1, 0.9))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    top = fig.add_subplot(1, 2, 2)
    colours = controller_colours({f.controller for f in flights})
    ref = flights[0].samples.reference_m
    obstacles = next((f.obstacles for f in flights if f.obstacles), ())
    extra = []
    if obstacles:
        ax3.add_collection3d(Poly3DCollection([face for b in obstacles for face in _box_faces(b.min_m, b.max_m)],
                                              facecolor=(0.6, 0.6, 0.6, 0.18), edgecolor=(0.4, 0.4, 0.4, 0.5),
                                              linewidth=0.5))
    for box in obstacles:
        top.add_patch(Rectangle(box.min_m[:2], box.max_m[0] - box.min_m[0], box.max_m[1] - box.min_m[1],
                                facecolor="0.85", edgecolor="0.55", linewidth=0.6, zorder=0))
    if obstacles:
        extra.append(Rectangle((0, 0), 1, 1, facecolor="0.85", edgecolor="0.55", label="obstacles"))
    ax3.plot(ref[:, 0], ref[:, 1], ref[:, 2], **REFERENCE_STYLE)
    top.plot(ref[:, 0], ref[:, 1], **REFERENCE_STYLE, zorder=3)
    for c, runs in _by_controller(flights).items():
        style = _line_style(runs)
        for f in runs:
            p = f.samples.position_m
            ax3.plot(p[:, 0], p[:, 1], p[:, 2], color=colours[c], **style)
            top.plot(p[:, 0], p[:, 1], color=colours[c], zorder=2, **style)
    start, end = flights[0].samples.position_m[0], ref[-1]
    for ax, n in ((ax3, 3), (top, 2)):
        ax.scatter(*start[:n], color="black", marker="o", s=25, zorder=4)
        ax.scatter(*end[:n], color="black", marker="s", s=25, zorder=4)
    extra += [Line2D([], [], color="black", marker="o", linestyle="none", markersize=5, label="take-off point"),
              Line2D([], [], color="black", marker="s", linestyle="none", markersize=5, label="reference end")]
    pts = np.vstack([ref] + [f.samples.position_m for f in flights])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = np.maximum(hi - lo, 1e-3)
    if obstacles:
        lo = np.minimum(lo, np.min([b.min_m for b in obstacles], axis=0))
        hi = np.maximum(hi, np.max([b.max_m for b in obstacles], axis=0))
        span = hi - lo
    ax3.set_box_aspect(tuple(np.maximum(span, 0.25 * span.max())))
    for axis in (ax3.xaxis, ax3.yaxis, ax3.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.set_title("3-D view")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_title("top view")
    top.set_aspect("equal", adjustable="datalim")
    top.grid(True, alpha=0.3)
    _legend(fig, flights, extra=extra)
    _title(fig, flights, "reference vs flown route")
    return _save(fig, path)


def plot_axis_tracking(flights: Sequence[RecordedFlight], path: str | Path) -> Path:
    """x, y, z against time (reference dashed) and the tracking error reference − flown (Figs. 9, 12, 15)."""
    fig = Figure(figsize=(12.5, 8.5), layout="constrained")
    fig.get_layout_engine().set(rect=(0, 0, 1, 0.93))
    axes = fig.subplots(3, 2, sharex=True)
    colours = controller_colours({f.controller for f in flights})
    ref = flights[0].samples
    for i, name in enumerate(AXIS_LABELS):
        pos_ax, err_ax = axes[i]
        pos_ax.plot(ref.t_s, ref.reference_m[:, i], **REFERENCE_STYLE, zorder=3)
        err_ax.axhline(0.0, **REFERENCE_STYLE)
        for c, runs in _by_controller(flights).items():
            style = _line_style(runs)
            for f in runs:
                s = f.samples
                pos_ax.plot(s.t_s, s.position_m[:, i], color=colours[c], **style)
                err_ax.plot(s.t_s, s.reference_m[:, i] - s.position_m[:, i], color=colours[c], **style)
        pos_ax.set_ylabel(f"{name} [m]")
        err_ax.set_ylabel(f"{name} error [m]")
        for ax in (pos_ax, err_ax):
            ax.grid(True, alpha=0.3)
    axes[0, 0].set_title("position")
    axes[0, 1].set_title("tracking error (reference − flown)")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    _legend(fig, flights)
    _title(fig, flights, "per-axis route tracking")
    return _save(fig, path)


def plot_euler_error(flights: Sequence[RecordedFlight], path: str | Path, split_s: float = ATTITUDE_SPLIT_S) -> Path:
    """Roll, pitch, yaw tracking error (setpoint − actual) [deg] over the whole flight, and after
    ``split_s`` on its own scale (Figs. 10, 13: take-off transient, then tracking)."""
    fig = Figure(figsize=(12.5, 8.0), layout="constrained")
    fig.get_layout_engine().set(rect=(0, 0, 1, 0.93))
    axes = fig.subplots(3, 2, sharex="col")
    colours = controller_colours({f.controller for f in flights})
    t_end = max(float(f.samples.t_s[-1]) for f in flights)
    error_deg = {id(f): np.degrees(attitude_error_rad(f.samples)) for f in flights}
    for i, name in enumerate(EULER_NAMES):
        full, rest = axes[i]
        rest_lo, rest_hi = np.inf, -np.inf
        for c, runs in _by_controller(flights).items():
            style = _line_style(runs)
            for f in runs:
                t = f.samples.t_s
                e = error_deg[id(f)][:, i]
                full.plot(t, e, color=colours[c], **style)
                later = t > split_s
                rest.plot(t[later], e[later], color=colours[c], **style)
                if later.any():
                    rest_lo, rest_hi = min(rest_lo, e[later].min()), max(rest_hi, e[later].max())
        full.axvspan(0.0, min(split_s, t_end), color="0.9", zorder=0)
        for ax in (full, rest):
            ax.axhline(0.0, color="black", linewidth=0.6)
            ax.grid(True, alpha=0.3)
            ax.set_ylabel(f"{name} error [deg]")
        if np.isfinite(rest_lo):
            pad = max(0.1 * (rest_hi - rest_lo), 0.05)
            rest.set_ylim(rest_lo - pad, rest_hi + pad)
            rest.set_xlim(split_s, t_end)
    axes[0, 0].set_title(f"whole flight (shaded: start window t ≤ {split_s:g} s)")
    axes[0, 1].set_title(f"t > {split_s:g} s (own scale)")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    _legend(fig, flights, reference=False)
    _title(fig, flights, "Euler-angle tracking error (setpoint − actual)")
    return _save(fig, path)


def _gain_units(gain: str) -> str:
    return {"kp": "1/s", "ki": "1/s²", "kd": "-"}[gain]


def plot_gains(flights: Sequence[RecordedFlight], path: str | Path) -> Path | None:
    """kp, ki, kd of the position PID in use per axis over time (solid), per controller, and the
    fuzzy scheduler's kp0, ki0, kd0 (dotted) where recorded; None if no flight has gains."""
    with_gains = [f for f in flights if f.gains is not None or f.fuzzy is not None]
    if not with_gains:
        return None
    fig = Figure(figsize=(12.5, 8.0), layout="constrained")
    fig.get_layout_engine().set(rect=(0, 0, 1, 0.93))
    axes = fig.subplots(3, 3, sharex=True)
    colours = controller_colours({f.controller for f in flights})
    any_fuzzy = False
    for c, runs in _by_controller(with_gains).items():
        style = _line_style(runs)
        for f in runs:
            for col, axis in enumerate(AXIS_LABELS):
                for row, gain in enumerate(GAIN_NAMES):
                    ax = axes[row, col]
                    key = f"{axis}.{gain}"
                    if f.gains is not None and key in f.gains:
                        ax.step(f.gains.t_s, f.gains[key], where="post", color=colours[c], **style)
                    if f.fuzzy is not None and f"{key}0" in f.fuzzy:
                        any_fuzzy = True
                        ax.step(f.fuzzy.t_s, f.fuzzy[f"{key}0"], where="post", color=colours[c],
                                linestyle=":", linewidth=1.2)
    for row, gain in enumerate(GAIN_NAMES):
        for col, axis in enumerate(AXIS_LABELS):
            ax = axes[row, col]
            ax.grid(True, alpha=0.3)
            ax.set_ylabel(f"{axis} {gain} [{_gain_units(gain)}]")
            ax.ticklabel_format(axis="y", useOffset=False)
            if row == 0:
                ax.set_title(f"{axis} axis")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    extra = []
    if any_fuzzy:
        extra = [Line2D([], [], color="0.3", linewidth=1.5, label="in use (solid)"),
                 Line2D([], [], color="0.3", linestyle=":", linewidth=1.2, label="fuzzy kp0/ki0/kd0 (dotted)")]
    _legend(fig, with_gains, reference=False, extra=extra)
    _title(fig, flights, "position-PID gains over time")
    return _save(fig, path)


RBF_ROWS = (("kp1", "kp1 [1/s]"), ("ki1", "ki1 [1/s²]"), ("kd1", "kd1 [-]"),
            ("rbf_jacobian", "Jacobian ∂y/∂u [-]"), ("identification_error", "identification error [m]"))


def plot_rbf_state(flights: Sequence[RecordedFlight], path: str | Path) -> Path | None:
    """RBF compensator state per axis (§IV): kp1, ki1, kd1, the Jacobian estimate of eq. (25) and
    the identifier's error; a vertical tick where its reset count rises. None if no flight has it."""
    with_rbf = [f for f in flights if f.rbf is not None]
    if not with_rbf:
        return None
    fig = Figure(figsize=(12.5, 10.0), layout="constrained")
    fig.get_layout_engine().set(rect=(0, 0, 1, 0.94))
    axes = fig.subplots(len(RBF_ROWS), 3, sharex=True)
    colours = controller_colours({f.controller for f in flights})
    any_reset = False
    for c, runs in _by_controller(with_rbf).items():
        style = _line_style(runs)
        for f in runs:
            for col, axis in enumerate(AXIS_LABELS):
                for row, (key, _) in enumerate(RBF_ROWS):
                    name = f"{axis}.{key}"
                    if name in f.rbf:
                        axes[row, col].step(f.rbf.t_s, f.rbf[name], where="post", color=colours[c], **style)
                resets = f"{axis}.resets"
                if resets in f.rbf:
                    r = f.rbf[resets]
                    for t in f.rbf.t_s[1:][np.diff(r) > 0]:
                        any_reset = True
                        for ax in axes[:, col]:
                            ax.axvline(t, color=colours[c], linewidth=0.8, linestyle="-.", alpha=0.6)
    for row, (_, label) in enumerate(RBF_ROWS):
        for col, axis in enumerate(AXIS_LABELS):
            ax = axes[row, col]
            ax.grid(True, alpha=0.3)
            ax.set_ylabel(f"{axis} {label}")
            if row == 0:
                ax.set_title(f"{axis} axis")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    extra = [Line2D([], [], color="0.3", linestyle="-.", linewidth=0.8, label="identifier reset")] if any_reset else []
    _legend(fig, with_rbf, reference=False, extra=extra)
    _title(fig, flights, "RBF gain compensation")
    return _save(fig, path)


def plot_telemetry(flights: Sequence[RecordedFlight], path: str | Path) -> Path | None:
    """The values each flight's laws name as telemetry (a controller plug-in's, e.g. ``a_cmd.x``),
    one panel per loop and name, over time. None if no flight recorded any."""
    panels = list(dict.fromkeys((loop, name) for f in flights for loop, series in f.telemetry.items()
                                for name in series.names))
    if not panels:
        return None
    fig = Figure(figsize=(12.5, 2.2 * len(panels) + 1.0), layout="constrained")
    fig.get_layout_engine().set(rect=(0, 0, 1, 0.94))
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    colours = controller_colours({f.controller for f in flights})
    with_telemetry = [f for f in flights if f.telemetry]
    for c, runs in _by_controller(with_telemetry).items():
        style = _line_style(runs)
        for f in runs:
            for ax, (loop, name) in zip(axes, panels):
                series = f.telemetry.get(loop)
                if series is not None and name in series:
                    ax.step(series.t_s, series[name], where="post", color=colours[c], **style)
    for ax, (loop, name) in zip(axes, panels):
        ax.grid(True, alpha=0.3)
        ax.set_ylabel(f"{loop}: {name}")
    axes[-1].set_xlabel("t [s]")
    _legend(fig, with_telemetry, reference=False)
    _title(fig, flights, "control-law telemetry")
    return _save(fig, path)


__all__ = ["controller_colours", "controller_order", "display_name", "plot_axis_tracking", "plot_euler_error",
           "plot_gains", "plot_rbf_state", "plot_routes", "plot_telemetry"]
