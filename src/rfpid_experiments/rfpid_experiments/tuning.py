"""The tuning protocol of ``rfpid tune``: the same search for every controller, on training routes only.

Every variant of ``config/variants.yaml`` with a ``tune`` section is tuned the same way:

- **Routes**: the training routes ``rfpid_trajectory.routes.TRAINING_CASES`` (steps, a circle, a
  Lissajous curve spanning the test routes' speeds and accelerations), never a test route
  (``TEST_CASES``: figure-8, saddle, urban); :func:`tune` refuses one and records the routes it
  flew in the tuned file.
- **Objective** (lower is better), the mean over routes × seeds of
  ``rmse_m + EFFORT_WEIGHT · control_effort_rms_radps + SATURATION_WEIGHT · saturation_time_s / sim_duration_s``,
  with ``FAILURE_COST`` for a failed flight: tracking error, plus a price on rotor activity
  (100 rad/s RMS of rotor command above hover costs 0.1 m) and on time at saturation (a flight
  saturated throughout costs 1 m).
- **Stable without the clips**: each trial also flies ``LIMITS_CHECK_CASES`` × seeds with the
  position loop's limits raised (``RAISED_LIMITS``: speed, acceleration, tilt); each of those
  flights that fails (leaves the flight or tracking envelope) adds ``FAILURE_COST`` / n to the
  objective, so a candidate that is stable only because the clips hold it loses to one that is
  stable without them. Their tracking is not scored: they ask only "does it stay stable?".
- **Seeds**: ``TRAINING_SEEDS`` by default, not the test seeds (0, 1, …), each the disturbance
  and the controller-initialisation seed of its flights.
- **Optimiser**: optuna's TPE sampler (multivariate, seeded): it spends exactly the trial budget
  it is given, takes bounded and log-scaled dimensions, and is reproducible from its seed with
  our deterministic flights. Trial 0 is the starting point (the base values), so a tuned
  controller is never worse on the training objective than where it started.
- **Free parameters and budget**: the ``tune.space`` of the variant, over the values of its
  ``tune.base`` variant's tuned file (e.g. FPID's fuzzy scaling over the tuned PID's velocity
  gains), with the same number of trials for every variant.
"""

from __future__ import annotations

import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import yaml

from rfpid_common.code_version import code_version
from rfpid_common.config_files import ConfigFileError, ParameterSet
from rfpid_common.parent_death import die_with_parent
from rfpid_experiments import variants as variant_files
from rfpid_experiments.flight_setup import node_values
from rfpid_experiments.flights import FlightSpec, fly_summary
from rfpid_trajectory.routes import TEST_CASES, TRAINING_CASES

EFFORT_WEIGHT = 1.0e-3       # m per rad/s of RMS rotor command above hover
SATURATION_WEIGHT = 1.0      # m per unit fraction of the flight at saturation
FAILURE_COST = 10.0          # m: a flight that failed
TRAINING_SEEDS = (1000, 1001)
#: The limits of the stability check (about twice the shipped ones; tilt 0.9 rad ~ 52 degrees).
RAISED_LIMITS = {"position_loop.max_speed_xy_mps": 16.0, "position_loop.max_speed_z_mps": 12.0,
                 "position_loop.max_accel_xy_mps2": 15.0, "position_loop.max_accel_z_mps2": 15.0,
                 "position_loop.max_tilt_rad": 0.9}
#: The training route where the clips bind (a climb into the limits, 5 m/s corners, a step).
LIMITS_CHECK_CASES = ("train_corners",)
OBJECTIVE = (f"mean over routes x seeds of rmse_m + {EFFORT_WEIGHT:g} * control_effort_rms_radps + "
             f"{SATURATION_WEIGHT:g} * saturation_time_s / sim_duration_s; a failed flight costs {FAILURE_COST:g}; "
             f"plus {FAILURE_COST:g} x the fraction of {', '.join(LIMITS_CHECK_CASES)} x seeds flights that fail with "
             "the limits raised (" + ", ".join(f"{k.split('.', 1)[1]} {v:g}" for k, v in RAISED_LIMITS.items()) + ")")


def flight_cost(summary: dict) -> float:
    """The objective's term of one flight (``rfpid run --json`` summary)."""
    if summary.get("status") != "ok":
        return FAILURE_COST
    value = summary["rmse_m"] + EFFORT_WEIGHT * summary["control_effort_rms_radps"] \
        + SATURATION_WEIGHT * summary["saturation_time_s"] / summary["sim_duration_s"]
    return value if math.isfinite(value) else FAILURE_COST


@dataclass
class TuneResult:
    variant: str
    best_objective: float
    start_objective: float
    best: dict[str, float]                  # dimension name → value
    parameters: dict[str, dict[str, Any]]   # node → parameters of the tuned file (base values included)
    routes_flown: list[str]
    seeds: list[int]
    trials: int
    wall_s: float
    base_file: Path | None


def _start_layers(config_dir: Path, v: variant_files.Variant) -> tuple[list, dict[str, dict[str, Any]], Path | None]:
    """The variant's structural overrides and its base's tuned values (not its own old tuned file)."""
    layers = variant_files.parameter_layers(config_dir, v, use_tuned=False)
    base_values: dict[str, dict[str, Any]] = {}
    base_file = None
    if v.tune_base is not None:
        base = variant_files.variant(config_dir, v.tune_base)
        tuned = variant_files.load_tuned(config_dir, base.tuned)
        if tuned is None:
            raise ConfigFileError(f"tune: {v.name} starts from the tuned values of {v.tune_base}: "
                                  f"run `rfpid tune --controller {v.tune_base}` first "
                                  f"({variant_files.tuned_path(config_dir, base.tuned)} is missing)")
        base_values = {node: dict(params) for node, params in tuned.parameters.items()}
        base_file = tuned.path
        layers.append((tuned.path, base_values))
    return layers, base_values, base_file


def _parameters(dimensions, point: dict[str, float], start: ParameterSet,
                base_values: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """node → parameters of one point of the search: the base values, then the point's (a
    vector parameter starts from its current value and gets the point's elements)."""
    out = {node: dict(values) for node, values in base_values.items()}
    for d in dimensions:
        node, _, key = d.key.partition(".")
        params = out.setdefault(node, {})
        if d.elements is None:
            params[key] = float(point[d.name])
        else:
            vector = list(params.get(key, node_values(start, node)[key]))
            for i in d.elements:
                vector[i] = float(point[d.name])
            params[key] = vector
    return out


def _start_point(dimensions, start: ParameterSet) -> dict[str, float]:
    """Each dimension's current value, clipped into its bounds."""
    point = {}
    for d in dimensions:
        node, _, key = d.key.partition(".")
        value = node_values(start, node)[key]
        value = float(value if d.elements is None else value[d.elements[0]])
        point[d.name] = min(max(value, d.low), d.high)
    return point


class _TrialFlights:
    """Flies one trial's flights: the scalar engine one flight per worker process, the batch
    engine one batch per worker process (rfpid_experiments.batch_grid.deal), or one batch per
    worker of a Dask cluster (``dask``: the scheduler's address). The pool outlives the trials."""

    def __init__(self, engine: str, workers: int | None, dask: str | None):
        if engine not in ("batch", "scalar"):
            raise ConfigFileError(f"engine: must be batch or scalar (got {engine!r})")
        if dask is not None and engine != "batch":
            raise ConfigFileError("dask: the cluster flies the batch engine; drop --engine scalar")
        self.engine, self.dask = engine, dask
        self.workers = workers or os.cpu_count() or 1
        self.pool = (ProcessPoolExecutor(max_workers=self.workers, initializer=die_with_parent, initargs=(os.getpid(),))
                     if dask is None else None)   # workers end with the command, also when it is SIGKILLed

    def __enter__(self) -> "_TrialFlights":
        return self

    def __exit__(self, *exc) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)

    def summaries(self, specs: list[FlightSpec]) -> list[dict]:
        if self.engine == "scalar":
            return [f.summary for f in self.pool.map(fly_summary, specs)]
        from rfpid_experiments.batch_engine import fly_batch
        from rfpid_experiments.batch_grid import deal

        if self.dask is not None:
            from rfpid_experiments.cluster import fly_on_cluster

            return [f.summary for f in fly_on_cluster(specs, self.dask)]
        batches = deal(specs, self.workers)
        out: list[dict | None] = [None] * len(specs)
        for indices, flights in zip(batches, self.pool.map(fly_batch, [[specs[i] for i in b] for b in batches])):
            for i, flight in zip(indices, flights):
                out[i] = flight.summary
        return out  # type: ignore[return-value]


def tune(config_dir: Path, name: str, budget: int, seeds: Sequence[int] = TRAINING_SEEDS,
         cases: Sequence[str] = TRAINING_CASES, workers: int | None = None, sampler_seed: int = 0,
         on_trial: Callable[[int, float, float], None] | None = None, engine: str = "scalar",
         dask: str | None = None) -> TuneResult:
    """Tune variant ``name`` with ``budget`` trials; see the module docstring. ``engine``: batch or
    scalar (the same flights, to 1e-9); ``dask``: fly each trial's flights on that Dask scheduler."""
    import optuna

    config_dir = Path(config_dir)
    forbidden = sorted(set(cases) & set(TEST_CASES))
    if forbidden:
        raise ConfigFileError(f"tune: refusing to tune on test route(s) {', '.join(forbidden)}")
    if budget < 1:
        raise ConfigFileError(f"budget: must be at least 1 trial (got {budget})")
    v = variant_files.variant(config_dir, name)
    if not v.tune_space:
        raise ConfigFileError(f"tune: variant {name} has no tune.space in {config_dir / variant_files.VARIANTS_FILE}")
    layers, base_values, base_file = _start_layers(config_dir, v)
    start = ParameterSet(config_dir, overrides=layers)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=sampler_seed, multivariate=True, n_startup_trials=max(3, budget // 5))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    study.enqueue_trial(_start_point(v.tune_space, start))
    flown: set[str] = set()
    t0 = time.monotonic()
    start_objective = math.nan
    with _TrialFlights(engine, workers, dask) as flights:
        for n in range(budget):
            trial = study.ask()
            point = {d.name: trial.suggest_float(d.name, d.low, d.high, log=d.log) for d in v.tune_space}
            overrides = {f"{node}.{key}": value
                         for node, values in _parameters(v.tune_space, point, start, base_values).items()
                         for key, value in values.items()}
            specs = [FlightSpec(case, name, seed, seed, None, overrides, str(config_dir), use_tuned=False)
                     for case in cases for seed in seeds]
            checks = [FlightSpec(case, name, seed, seed, None, {**overrides, **RAISED_LIMITS}, str(config_dir),
                                 use_tuned=False) for case in LIMITS_CHECK_CASES for seed in seeds]
            flown.update(s.case for s in specs)
            summaries = flights.summaries(specs + checks)
            costs = [flight_cost(summary) for summary in summaries[:len(specs)]]
            unstable = sum(summary.get("status") != "ok" for summary in summaries[len(specs):])
            value = float(sum(costs) / len(costs)) + FAILURE_COST * unstable / max(1, len(checks))
            study.tell(trial, value)
            if n == 0:
                start_objective = value
            if on_trial:
                on_trial(n, value, study.best_value)
    best = dict(study.best_params)
    parameters = _parameters(v.tune_space, best, start, base_values)
    return TuneResult(name, float(study.best_value), start_objective, best, parameters, sorted(flown), list(seeds),
                      budget, time.monotonic() - t0, base_file)


@dataclass(frozen=True)
class TunedWrite:
    """What :func:`write_tuned` did: ``path`` written, or kept as it was for ``reason``."""
    path: Path
    written: bool
    reason: str = ""


def kept_reason(path: Path, result: TuneResult) -> str:
    """Why the tuned file at ``path`` must not be replaced by ``result`` ("" if it may): it holds a
    recorded objective no worse than ``result``'s on the same routes, seeds and objective, or one
    that cannot be compared with it (other routes, seeds or objective, or none that can be read)."""
    if not path.exists():
        return ""
    try:
        provenance = (yaml.safe_load(path.read_text(encoding="utf-8")) or {}).get("provenance") or {}
        recorded = float(provenance["best_objective"])
        measured_on = (list(provenance["routes"]), [int(x) for x in provenance["seeds"]], provenance["objective"])
    except (OSError, UnicodeDecodeError, yaml.YAMLError, AttributeError, KeyError, TypeError, ValueError):
        return "it records no objective this run can be compared with"
    if measured_on != (list(result.routes_flown), list(result.seeds), OBJECTIVE):
        routes, seeds, _ = measured_on
        return (f"its objective {recorded:.4f} was measured on routes {', '.join(map(str, routes))} x seeds "
                f"{', '.join(map(str, seeds))} (or by another objective), so it cannot be compared with this run's")
    if not recorded > result.best_objective:
        return f"its recorded objective {recorded:.4f} is no worse than the {result.best_objective:.4f} found now"
    return ""


def write_tuned(config_dir: Path, result: TuneResult, command: str, sampler_seed: int, out: Path | None = None,
                force: bool = False) -> TunedWrite:
    """``config/tuned/<variant>.yaml`` (or ``out``) with the parameters and their provenance,
    unless the file there is better or cannot be compared (:func:`kept_reason`) and not ``force``."""
    import optuna

    v = variant_files.variant(config_dir, result.variant)
    path = Path(out) if out is not None else variant_files.tuned_path(config_dir, v.tuned or v.name)
    reason = "" if force else kept_reason(path, result)
    if reason:
        return TunedWrite(path, False, reason)
    path.parent.mkdir(parents=True, exist_ok=True)
    provenance = {
        "command": command, "variant": result.variant,
        "base": str(result.base_file.relative_to(config_dir)) if result.base_file else None,
        "routes": result.routes_flown, "seeds": result.seeds, "objective": OBJECTIVE,
        "budget_trials": result.trials,
        "optimiser": f"optuna {optuna.__version__} TPESampler(seed={sampler_seed}, multivariate=True); "
                     "trial 0 = the starting values",
        "space": {d.name: [d.low, d.high] + (["log"] if d.log else []) for d in v.tune_space},
        "best": {k: float(x) for k, x in result.best.items()},
        "best_objective": result.best_objective, "start_objective": result.start_objective,
        "wall_s": round(result.wall_s, 1), "code_version": code_version(),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    header = (f"# Tuned by `{command}` on the training routes {', '.join(result.routes_flown)} (never a test route).\n"
              "# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.\n")
    path.write_text(header + yaml.safe_dump({"provenance": provenance, "parameters": result.parameters},
                                            sort_keys=False, default_flow_style=None))
    return TunedWrite(path, True)


def command_line(argv: Sequence[str] | None = None, config_dir: Path | None = None) -> str:
    """The ``rfpid`` command as typed, for a tuned file's provenance: without this machine's paths,
    a path inside ``config_dir`` written as ``config/…`` (the folder the tuned file belongs to)."""
    words = list(sys.argv[1:] if argv is None else argv)
    if config_dir is not None:
        root = Path(config_dir).resolve()
        for i, word in enumerate(words):
            path = Path(word).resolve() if word and not word.startswith("-") else None
            if path is not None and (path == root or root in path.parents):
                words[i] = Path("config", path.relative_to(root)).as_posix()
    return "rfpid " + " ".join(words)
