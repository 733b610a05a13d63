"""The batch engine: N independent headless flights advanced in lockstep as arrays (no rclpy).

:class:`~rfpid_experiments.headless_run.ClosedLoop` flies one flight in a Python loop;
:class:`BatchClosedLoop` flies many at once with the same tick schedule (see
:mod:`rfpid_experiments.headless_run`), every quantity an array over the vehicle axis:

- the plant (eq. 1–5, RK4, drag schedule, wind, model mismatch, ground contact) and the odometry
  sensor: :mod:`rfpid_sim.batch_plant`, :mod:`rfpid_sim.wind`, :mod:`rfpid_sim.odometry_sensor`;
- the cascade (eq. 10–16) or SE(3), FPID's fuzzy scheduler (§III) and RFPID's RBF compensator
  (§IV): :mod:`rfpid_control.batch_position_loop`, :mod:`rfpid_control.batch_attitude_loop`,
  :mod:`rfpid_control.gain_schedule`;
- the route, sampled once per distinct route on the tick grid;
- the flight envelope after every tick: a failed flight leaves the batch with its reason, the
  others go on; a flight that reached its last tick leaves it too;
- the metrics and the status, judged per flight on its samples by
  :func:`rfpid_experiments.flight_outcome.judge_flight`, as every other engine judges them.

Flights in one call may differ in route, seed, scenario, duration, controller and every numeric
parameter. One batch holds the flights of one :func:`plant_kind` (the three rates) in one
plant; inside it, the flights whose controllers are of one :func:`controller_kind` (control law,
gain source, scheduled loops) share their controllers' arrays. Each component computes what
its scalar counterpart computes, with the same arithmetic in the same order, so a flight's
metrics equal the scalar engine's (``rfpid run``) to rounding (test_batch_engine.py checks 1e-9
relative over routes × controllers × seeds × scenarios).

Memory: the engine state is a few KiB per vehicle (``bench/bench_batch.py`` prints it); the
logged time series are extra: 14 float64 per vehicle and tick (~0.56 MB per 20 s flight at
250 Hz), kept until the batch ends so that the metrics are the scalar engine's.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from rfpid_common.config_files import ConfigFileError, default_config_dir
from rfpid_common.parameter_spec import ConfigError, check_seed
from rfpid_common.seed_streams import SENSOR_NOISE, stream_seed
from rfpid_common.state_estimate import BatchStateEstimate, quaternion_to_euler_array
from rfpid_control.controller_plugins import (
    LawContext,
    Measured,
    PluginError,
    bad_output,
    build_batch_law,
    law_failure,
    law_of,
)
from rfpid_control.gain_schedule import BatchGainSchedule
from rfpid_control.position_loop import BatchReference
from rfpid_experiments.flight_metrics import FlightSamples
from rfpid_experiments.flight_outcome import judge_flight
from rfpid_experiments.flight_setup import RunSetup, actuator_limits, load_run_setup, obstacle_boxes, tracking_from_s
from rfpid_experiments.flights import Flight, FlightSpec
from rfpid_experiments.headless_run import ClosedLoop, RunResult
from rfpid_sim.odometry_sensor import BatchOdometrySensor
from rfpid_sim.quadrotor_plant import BatchQuadrotorPlant
from rfpid_trajectory.route_validation import non_finite_field

#: Columns of the per-tick log: true position (3), true Euler angles (3), attitude setpoint's Euler
#: angles (3), rotor commands (4), thrust setpoint (1).
LOG_COLUMNS = 14
PROGRESS_EVERY_TICKS = 25


def plant_kind(s: RunSetup) -> tuple:
    """What must be equal for two flights to share a batch (one plant, one tick loop): the three rates."""
    t = s.timing
    return (t.physics_rate_hz, t.attitude_rate_hz, t.position_rate_hz)


def controller_kind(s: RunSetup) -> tuple:
    """What must be equal for two flights of a batch to share their controllers' arrays: the control
    laws (with what their ``batch_key`` says must be equal), and for FPID/RFPID the scheduled loops,
    their rule bases and the RBF structure."""
    key: tuple = (s.position.law, s.attitude.law)
    for (loop, law), context in zip((("position", s.position.law), ("attitude", s.attitude.law)), law_contexts([s])):
        batch_key = law_of(loop, law).batch_key
        if batch_key is not None:
            key += (loop, batch_key(context[0]))
    if s.mode != "pid":
        loops = s.schedule.scheduled_loops
        key += (s.mode, loops, s.schedule.adaptation_enabled, tuple(s.rule_bases[loop].path for loop in loops))
        if s.mode == "rfpid" and s.schedule.adaptation_enabled:
            key += tuple((s.schedule.rbf[loop].hidden_nodes, s.schedule.rbf[loop].jacobian_source,
                          s.schedule.rbf[loop].jacobian_sign_prior) for loop in loops)
    return key


def law_contexts(setups: Sequence[RunSetup]) -> tuple[list[LawContext], list[LawContext]]:
    """The position-law and attitude-law contexts of ``setups`` (headless_run.build_laws, per row)."""
    t = setups[0].timing
    return ([LawContext(s.position.law, "position", s.position_values, s.position, s.airframe,
                        1.0 / t.position_rate_hz, s.init_seed) for s in setups],
            [LawContext(s.attitude.law, "attitude", s.attitude_values, s.attitude, s.airframe, t.tick_s, s.init_seed)
             for s in setups])


def per_flight_laws(s: RunSetup) -> list[str]:
    """The laws of ``s`` that have no form over rows (a plug-in without ``batch``): its flights are
    flown one by one, by the scalar engine, inside a batch run."""
    return [f"{law} ({loop})" for loop, law in (("position", s.position.law), ("attitude", s.attitude.law))
            if law_of(loop, law).batch is None]


class _ControllerGroup:
    """The position and attitude laws of the rows of a batch that share a :func:`controller_kind`
    (``rows``: their places in the batch's arrays), and their latest attitude setpoint."""

    def __init__(self, setups: Sequence[RunSetup], rows: np.ndarray):
        self.rows = rows
        s0 = setups[0]
        position, attitude = law_contexts(setups)
        self.names = (s0.position.law, s0.attitude.law)
        # What each law reads besides the odometry (ControlLaw.reads): given as Measured of arrays.
        self.reads = (bool(law_of("position", s0.position.law).reads), bool(law_of("attitude", s0.attitude.law).reads))
        self.setpoint, self.broken = None, None
        try:
            self._build(setups, position, attitude)
        except PluginError as err:   # ClosedLoop: a law that cannot be built fails its flights before tick 0
            self.broken = str(err)

    def _build(self, setups: Sequence[RunSetup], position: list[LawContext], attitude: list[LawContext]) -> None:
        s0 = setups[0]
        self.position_loop = build_batch_law("position", position)
        if s0.mode != "pid":   # FPID/RFPID schedule the cascade's gains (law_of checked the law takes them)
            schedules = {loop: BatchGainSchedule(loop, s0.mode, s0.rule_bases[loop], [s.schedule for s in setups],
                                                 [s.init_seed for s in setups], position[0].dt_s)
                         for loop in s0.schedule.scheduled_loops}
            self.position_loop.gain_schedule = schedules.get("position")
            self.position_loop.velocity_gain_schedule = schedules.get("velocity")
        self.attitude_loop = build_batch_law("attitude", attitude)

    def update(self, k: int, every: int, t_s: float, est: BatchStateEstimate, ref: BatchReference,
               measured: Measured | None = None) -> tuple:
        """(rotor commands (n, 4), {group row: why it failed}) of tick k: the position law on a position
        tick, then the attitude law (a law that reads the IMU or the rotor speeds gets ``measured``, the
        rows' arrays); a law that raises fails every row, a row whose output is not finite fails alone
        (controller_plugins.bad_output: the scalar engine's words)."""
        n = len(self.rows)
        if self.broken is not None:
            return None, dict.fromkeys(range(n), self.broken)
        loop, failed = "position", {}
        try:
            if k % every == 0:
                sp = self.setpoint = self.position_loop.update(est, ref, *((measured,) if self.reads[0] else ()))
                out = np.concatenate([np.reshape(sp.quaternion_wxyz, (n, 4)), np.reshape(sp.thrust_n, (n, 1))], 1)
                failed = self._non_finite(loop, out, t_s)
            loop = "attitude"
            cmd = np.reshape(np.asarray(self.attitude_loop.update(est, self.setpoint,
                                                                  *((measured,) if self.reads[1] else ())),
                                        dtype=float), (n, 4))
        except Exception as err:  # noqa: BLE001 - a law's failure, reported in one line for its flights
            line = law_failure(self.names[loop == "attitude"], loop, f"update raised {type(err).__name__}: {err}")
            return None, {**dict.fromkeys(range(n), line), **failed}
        return cmd, {**self._non_finite("attitude", cmd, t_s), **failed}

    def _non_finite(self, loop: str, out: np.ndarray, t_s: float) -> dict[int, str]:
        name = self.names[loop == "attitude"]
        return {int(r): law_failure(name, loop, bad_output(loop, out[r].tolist(), "", t_s))
                for r in np.flatnonzero(~np.isfinite(out).all(axis=1))}

    def take(self, members: np.ndarray) -> None:
        """Keep only the group's rows ``members`` (positions within the group)."""
        if self.broken is not None:
            return
        self.position_loop.take(members)
        self.attitude_loop.take(members)
        if self.setpoint is not None:
            self.setpoint = self.setpoint.take(members)


class _RouteTable:
    """The references of a batch's distinct routes on the tick grid, and where each turns non-finite."""

    def __init__(self, routes: Sequence, n_ticks: Sequence[int], tick_s: float):
        self.index_of: dict[int, int] = {}
        for route, n in zip(routes, n_ticks):
            self.index_of.setdefault(id(route), len(self.index_of))
        distinct = {id(r): r for r in routes}
        longest = max(n_ticks) + 1
        n_routes = len(self.index_of)
        self.position_m = np.zeros((n_routes, longest, 3))
        self.velocity_mps = np.zeros((n_routes, longest, 3))
        self.acceleration_mps2 = np.zeros((n_routes, longest, 3))
        self.yaw_rad = np.zeros((n_routes, longest))
        self.first_bad_tick = np.full(n_routes, longest + 1)
        self.bad_reason: dict[int, str] = {}
        for rid, i in self.index_of.items():
            route = distinct[rid]
            for k in range(longest):
                t_k = k * tick_s
                ref = route.sample(t_k)
                bad = non_finite_field(ref)
                if bad is not None:   # ClosedLoop.run: a route gone bad in flight fails the flight there
                    self.first_bad_tick[i] = k
                    self.bad_reason[i] = f"reference: non-finite {bad} at t={t_k:.3f} s"
                    break
                self.position_m[i, k] = ref.position_m
                self.velocity_mps[i, k] = ref.velocity_mps
                self.acceleration_mps2[i, k] = ref.acceleration_mps2
                self.yaw_rad[i, k] = ref.yaw_rad

    def rows(self, routes: Sequence) -> np.ndarray:
        return np.array([self.index_of[id(r)] for r in routes])

    def at(self, route_rows: np.ndarray, k: int) -> BatchReference:
        return BatchReference(self.position_m[route_rows, k], self.velocity_mps[route_rows, k],
                              self.acceleration_mps2[route_rows, k], self.yaw_rad[route_rows, k])


class BatchClosedLoop:
    """Plant + route + controllers for flights of one :func:`plant_kind`; ``run()`` flies them all."""

    def __init__(self, setups: Sequence[RunSetup]):
        setups = list(setups)
        if not setups:
            raise ValueError("a batch needs at least one flight")
        if len({plant_kind(s) for s in setups}) != 1:
            raise ValueError("the flights of one BatchClosedLoop must be of one plant_kind (see fly_setups)")
        self.setups = setups
        t = setups[0].timing
        self.plant = BatchQuadrotorPlant([s.airframe for s in setups], t.physics_rate_hz, [s.seed for s in setups],
                                         [s.disturbances.wind for s in setups],
                                         [s.disturbances.mismatch for s in setups])
        self.sensor = BatchOdometrySensor([s.disturbances.sensor for s in setups],
                                          [stream_seed(s.seed, SENSOR_NOISE) for s in setups])
        kinds: dict[tuple, list[int]] = {}
        for i, s in enumerate(setups):
            kinds.setdefault(controller_kind(s), []).append(i)
        self.groups = [_ControllerGroup([setups[i] for i in rows], np.array(rows)) for rows in kinds.values()]

    def run(self, on_progress: Callable[[float], None] | None = None) -> list[RunResult]:
        """Fly every flight to its end or its failure; results in the order of the setups.
        ``on_progress(vehicle_seconds)``: sim seconds flown, summed over the vehicles, since the last call."""
        setups = self.setups
        t = setups[0].timing
        tick_s, every, steps = t.tick_s, t.ticks_per_position_update, t.physics_steps_per_tick
        n_ticks = np.array([int(round(s.duration_s / tick_s)) for s in setups])
        routes = _RouteTable([s.route for s in setups], n_ticks, tick_s)
        n = len(setups)
        log = np.zeros((int(n_ticks.max()) + 1, n, LOG_COLUMNS))
        logged = np.zeros(n, dtype=int)          # ticks logged per flight
        status = ["ok"] * n
        alive = np.arange(n)                     # the batch's rows, as indices of the setups
        route_rows = routes.rows([s.route for s in setups])
        envelopes = [s.envelope for s in setups]
        pending_s = 0.0
        for k in range(int(n_ticks.max()) + 1):
            bad = routes.first_bad_tick[route_rows] == k
            if bad.any():
                for row in np.flatnonzero(bad):
                    status[alive[row]] = routes.bad_reason[route_rows[row]]
                alive, route_rows, envelopes = self._take(np.flatnonzero(~bad), alive, route_rows, envelopes)
                if not len(alive):
                    break
            position, quaternion, velocity_body, rate = self.plant.estimate_arrays()
            measured = self.sensor.measure(k * tick_s, position, quaternion, velocity_body, rate, self.plant.on_ground)
            ref = routes.at(route_rows, k)
            # what the plant node publishes on imu and rotor_speeds at this tick, for laws that read them
            reads = (self.plant.specific_force_arrays(), self.plant.x[:, 13:17].copy()) if any(
                any(g.reads) for g in self.groups if g.broken is None) else None
            cmd = np.empty((len(alive), 4))
            row = log[k]
            broken: dict[int, str] = {}        # batch row -> why its law broke at this tick
            for group in self.groups:
                rows = group.rows
                whole = len(self.groups) == 1
                est = BatchStateEstimate(*(m if whole else m[rows] for m in measured))
                given = None if reads is None else Measured(*(r if whole else r[rows] for r in reads))
                out, failed = group.update(k, every, k * tick_s, est, ref if whole else ref.take(rows), given)
                broken.update((int(rows[r]), why) for r, why in failed.items())
                if out is None:
                    continue
                cmd[rows] = out
                flights = alive[rows]
                row[flights, 6:9] = group.setpoint.euler_rad
                row[flights, 13] = group.setpoint.thrust_n
            if broken:   # ClosedLoop.run: the flight fails at this tick, which is not logged
                for r, why in broken.items():
                    status[alive[r]] = why
                keep = np.setdiff1d(np.arange(len(alive)), list(broken))
                position, quaternion, cmd = position[keep], quaternion[keep], cmd[keep]
                alive, route_rows, envelopes = self._take(keep, alive, route_rows, envelopes)
                if not len(alive):
                    break
            row[alive, 0:3] = position
            row[alive, 3:6] = quaternion_to_euler_array(quaternion)
            row[alive, 9:13] = cmd
            logged[alive] = k + 1
            done = n_ticks[alive] == k
            if done.any():
                keep = np.flatnonzero(~done)
                cmd = cmd[keep]
                alive, route_rows, envelopes = self._take(keep, alive, route_rows, envelopes)
                if not len(alive):
                    break
            self.plant.advance(cmd, steps)
            failed = self.plant.violations(envelopes)
            if failed:
                for r, reason in failed:
                    status[alive[r]] = reason
                keep = np.setdiff1d(np.arange(len(alive)), [r for r, _ in failed])
                alive, route_rows, envelopes = self._take(keep, alive, route_rows, envelopes)
                if not len(alive):
                    break
            pending_s += len(alive) * tick_s
            if on_progress is not None and k % PROGRESS_EVERY_TICKS == 0:
                on_progress(pending_s)
                pending_s = 0.0
        if on_progress is not None and pending_s:
            on_progress(pending_s)
        return [self._result(i, status[i], log[:logged[i], i], routes, route_index)
                for i, route_index in enumerate(routes.rows([s.route for s in setups]))]

    def _take(self, keep: np.ndarray, alive, route_rows, envelopes):
        """Drop every row of the batch but ``keep`` (flights that ended or failed leave it)."""
        self.plant.take(keep)
        self.sensor.take(keep)
        place = np.full(len(alive), -1)
        place[keep] = np.arange(len(keep))
        groups = []
        for group in self.groups:
            members = np.flatnonzero(place[group.rows] >= 0)
            if len(members):
                group.take(members)
                group.rows = place[group.rows[members]]
                groups.append(group)
        self.groups = groups
        return alive[keep], route_rows[keep], [envelopes[i] for i in keep]

    def _result(self, i: int, plant_status: str, rows: np.ndarray, routes: _RouteTable, route_index: int) -> RunResult:
        s = self.setups[i]
        n = len(rows)
        samples = FlightSamples(
            t_s=np.arange(n) * s.timing.tick_s, position_m=rows[:, 0:3].copy(),
            reference_m=routes.position_m[route_index, :n].copy(), euler_rad=rows[:, 3:6].copy(),
            euler_setpoint_rad=rows[:, 6:9].copy(), rotor_command_radps=rows[:, 9:13].copy(),
            thrust_setpoint_n=rows[:, 13].copy())
        outcome = judge_flight(plant_status, samples, s.tracking, actuator_limits(s), obstacle_boxes(s.route),
                               tracking_from_s(s.route))
        return RunResult(setup=s, status=outcome.status, samples=samples,
                         metrics=outcome.metrics if outcome.status == "ok" else {})


def fly_setups(setups: Sequence[RunSetup], on_progress: Callable[[float], None] | None = None) -> list[RunResult]:
    """Fly validated setups on the batch engine, one batch per :func:`plant_kind` (a setup with a law
    that has no form over rows, :func:`per_flight_laws`, by the scalar engine); results in setup order."""
    groups: dict[tuple, list[int]] = {}
    results: list[RunResult | None] = [None] * len(setups)
    for i, s in enumerate(setups):
        if per_flight_laws(s):   # a law without a form over rows: flown alone, as `rfpid run` flies it
            results[i] = ClosedLoop(s).run()
            if on_progress is not None:
                on_progress(float(results[i].samples.t_s[-1]) if len(results[i].samples.t_s) else 0.0)
        else:
            groups.setdefault(plant_kind(s), []).append(i)
    for indices in groups.values():
        for i, result in zip(indices, BatchClosedLoop([setups[i] for i in indices]).run(on_progress)):
            results[i] = result
    return results  # type: ignore[return-value]


def load_setups(specs: Sequence[FlightSpec]) -> list[RunSetup]:
    """:func:`load_run_setup` of every spec; flights that differ only in their seeds share one load
    (and one route object, so the route is sampled once)."""
    loaded: dict[tuple, RunSetup] = {}
    setups = []
    for spec in specs:
        config_dir = Path(spec.config_dir) if spec.config_dir else default_config_dir()
        key = (str(config_dir), spec.case, spec.controller, spec.duration_s, repr(sorted(dict(spec.overrides).items())),
               spec.use_tuned, spec.scenario)
        if key not in loaded:
            loaded[key] = load_run_setup(config_dir, spec.case, spec.controller, spec.seed, spec.duration_s,
                                         init_seed=spec.init_seed, overrides=dict(spec.overrides) or None,
                                         use_tuned=spec.use_tuned, scenario=spec.scenario)
        init_seed = spec.seed if spec.init_seed is None else spec.init_seed
        for name, value in (("seed", spec.seed), ("init_seed", init_seed)):   # as load_run_setup checks them
            try:
                check_seed(name, value)
            except ConfigError as err:
                raise ConfigFileError(str(err)) from None
        setups.append(dataclasses.replace(loaded[key], seed=int(spec.seed), init_seed=int(init_seed)))
    return setups


def fly_batch(specs: Sequence[FlightSpec], on_progress: Callable[[float], None] | None = None,
              keep_samples: bool = False) -> list[Flight]:
    """Fly ``specs`` on the batch engine; Flights in spec order (time series only if ``keep_samples``).
    ``on_progress(vehicle_seconds)`` is called as the batch advances."""
    results = fly_setups(load_setups(specs), on_progress)
    return [Flight(spec, r.status, r.summary(), r.samples if keep_samples else None) for spec, r in zip(specs, results)]
