"""Mutation score of the core modules against the fast core tests, with mutmut.

    .venv/bin/python bench/mutation_score.py [--modules quadrotor_plant pid_axis ...] [--workdir DIR] [--max-children N]

Prints killed / total per module and in all, and lists every surviving mutant (its name and
diff) so each one can be killed by a unit test or explained. A benchmark, not part of CI, and a
long one: with one parallel child (``--max-children 1``) the plant modules alone ran 1 306 of their
3 836 mutants in 49 minutes (docs/mutation_survivors.md).

Why mutmut (3.x): it mutates each function through a trampoline and runs, per mutant, only
the tests that call that function (found by a first, instrumented run), forking from one
process that has already imported numpy and the tests; cosmic-ray rewrites the file on disk
and starts the test command afresh for every mutant, which costs a pytest start-up (~1.5 s
here) per mutant, several times the whole mutmut run for our ~2 000 mutants.

mutmut derives a module's name from its path below ``src/``, while our packages live in
``src/<pkg>/<pkg>/``; the run therefore works in a scratch copy with the layout mutmut expects
(``src/<pkg>/*.py``, ``test/``, ``config/``), never in the repository.

The laws are numba kernels (docs/architecture.md, "Kernels"). mutmut cannot see inside compiled
code, so the scratch copy runs them as plain Python: the ``@njit`` decorators of the mutated
modules are removed (mutmut then trampolines the kernels like any function) and every test runs
with ``NUMBA_DISABLE_JIT=1`` (a compiled kernel of another module could not call a trampolined
one). A mutant of a kernel is thus killed by the same unit tests, in the same Python semantics
the kernels are written to keep.
"""

from __future__ import annotations

import argparse
import configparser
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# The core modules (plant, mixing, PID, loops, fuzzy, RBF, metrics, timing) plus the
# flight envelope (hard landing, leaving the volume).
CORE_MODULES = {
    "quadrotor_plant": "rfpid_sim", "rotor_mixing": "rfpid_common", "sim_timing": "rfpid_common",
    "flight_envelope": "rfpid_sim", "air_drag": "rfpid_sim",
    "pid_axis": "rfpid_control", "position_loop": "rfpid_control", "attitude_loop": "rfpid_control",
    "membership": "rfpid_control", "fuzzy_scheduler": "rfpid_control", "rbf_compensator": "rfpid_control",
    "gain_schedule": "rfpid_control", "se3_position_law": "rfpid_control", "se3_attitude_law": "rfpid_control",
    "wind": "rfpid_sim", "odometry_sensor": "rfpid_sim", "state_estimate": "rfpid_common",
    "flight_metrics": "rfpid_experiments",
    "second_order_filter": "rfpid_control", "indi_attitude_law": "rfpid_control", "indi_position_law": "rfpid_control",
    "l1_adaptation": "rfpid_control", "acceleration_augmentation": "rfpid_control",
}
# A numba decorator line (``@njit`` with or without arguments).
NJIT_LINE = re.compile(r"^\s*@(numba\.)?njit\b.*$\n", re.MULTILINE)

# Only the tests of the core marker: test/conftest.py gives it to every test not marked graph or
# process; the few graph tests in CORE_TESTS files need a ROS graph and take tens of seconds.
CORE_ONLY = "not graph and not process"

# The fast core tests (no DDS, no subprocesses, no grid of closed-loop flights): what a mutant of a
# core module must fail. test_controllers.py (30 closed-loop flights per controller) is left out:
# a mutant that only it can see is a gap of the unit tests.
CORE_TESTS = [
    "test/rfpid_control/test_pid_axis.py",
    "test/rfpid_control/test_attitude_loop.py",
    "test/rfpid_control/test_position_loop.py",
    "test/rfpid_common/test_sim_timing.py",
    "test/rfpid_control/test_gain_schedule.py",
    "test/rfpid_common/test_rotor_mixing.py",
    "test/rfpid_sim/test_quadrotor_plant.py",
    "test/rfpid_sim/test_air_drag.py",
    "test/rfpid_sim/test_flight_envelope.py",
    "test/rfpid_control/test_membership.py",
    "test/rfpid_control/test_fuzzy_scheduler.py",
    "test/rfpid_control/test_rbf_compensator.py",
    "test/rfpid_control/test_adaptive_closed_loop.py",
    "test/rfpid_experiments/test_flight_metrics.py",
    "test/rfpid_control/test_se3_position_law.py",
    "test/rfpid_control/test_se3_attitude_law.py",
    "test/rfpid_control/test_se3_control.py",
    "test/rfpid_sim/test_wind.py",
    "test/rfpid_sim/test_odometry_sensor.py",
    "test/rfpid_common/test_state_estimate.py",
    # The row classes (N vehicles) live in the core modules since the kernels: their tests.
    "test/rfpid_sim/test_batch_plant.py",
    "test/rfpid_control/test_batch_control_laws.py",
    "test/rfpid_control/test_batch_schedulers.py",
    # the adaptive baselines' kernels (INDI, L1, the measurement filter)
    "test/rfpid_control/test_second_order_filter.py",
    "test/rfpid_control/test_indi_laws.py",
    "test/rfpid_control/test_l1_adaptation.py",
]


def prepare(workdir: Path, modules: list[str]) -> None:
    if workdir.exists():
        shutil.rmtree(workdir)
    (workdir / "src").mkdir(parents=True)
    for pkg_dir in sorted((REPO / "src").iterdir()):
        inner = pkg_dir / pkg_dir.name
        if inner.is_dir():
            shutil.copytree(inner, workdir / "src" / pkg_dir.name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(REPO / "test", workdir / "test", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(REPO / "config", workdir / "config")
    tests = [t for t in CORE_TESTS if (REPO / t).exists()]
    paths = [f"src/{CORE_MODULES[m]}/{m}.py" for m in modules]
    for path in paths:   # the kernels as plain Python functions, which mutmut can mutate
        module = workdir / path
        module.write_text(NJIT_LINE.sub("", module.read_text()))

    def toml_list(items):
        return "[" + ", ".join(json.dumps(i) for i in items) + "]"

    (workdir / "pyproject.toml").write_text(
        "[tool.mutmut]\n"
        f"source_paths = [\"src\"]\n"
        f"only_mutate = {toml_list(paths)}\n"
        f"pytest_add_cli_args_test_selection = {toml_list(tests)}\n"
        f"pytest_add_cli_args = {toml_list(['-p', 'no:cacheprovider', '-q', '-m', CORE_ONLY])}\n"
        "also_copy = [\"test\", \"config\"]\n"
        "use_git_change_detection = false\n")
    # The repository's markers (graph, process, ...), so that ``-m`` can leave out the tests that
    # start DDS graphs or processes (a core test file may hold a few: test_se3_control.py).
    ini = configparser.ConfigParser(interpolation=None)
    ini.read(REPO / "pytest.ini")
    markers = "".join(f"\n    {line}" for line in ini.get("pytest", "markers").splitlines() if line.strip())
    (workdir / "pytest.ini").write_text(f"[pytest]\ntestpaths = test\npythonpath = test/support\nmarkers ={markers}\n")


def read_results(workdir: Path) -> dict[str, dict[str, int | None]]:
    """``{module: {mutant name: exit code}}`` from mutmut's ``mutants/**/*.meta`` files."""
    out: dict[str, dict[str, int | None]] = {}
    for meta in sorted((workdir / "mutants" / "src").rglob("*.py.meta")):
        data = json.loads(meta.read_text())
        out[meta.name[: -len(".py.meta")]] = data.get("exit_code_by_key", {})
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--modules", nargs="+", default=list(CORE_MODULES), choices=list(CORE_MODULES))
    parser.add_argument("--workdir", type=Path, default=Path("/tmp/rfpid-mutation"))
    parser.add_argument("--max-children", type=int, default=None, help="parallel mutants (default: mutmut's: cores)")
    parser.add_argument("--show-diffs", action="store_true", help="print the diff of every surviving mutant")
    args = parser.parse_args()
    prepare(args.workdir, args.modules)
    mutmut = [sys.executable, "-m", "mutmut"]
    command = [*mutmut, "run"] + ([f"--max-children={args.max_children}"] if args.max_children else [])
    t0 = time.monotonic()
    proc = subprocess.run(command, cwd=args.workdir, env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    wall = time.monotonic() - t0
    if proc.returncode != 0:
        print(f"mutmut run failed ({proc.returncode})", file=sys.stderr)
        return proc.returncode
    results = read_results(args.workdir)
    print(f"\nmutation score (mutmut, {len(CORE_TESTS)} core test files, {wall:.0f} s wall):")
    total_killed = total = 0
    survivors: list[str] = []
    for module, codes in results.items():
        # exit code: 1 = a test failed (killed), 0 = every test passed (survived), None = not run,
        # 33 = no test covers it, 34 = skipped, 36/-24/-9/... = timeout or crash (counted killed)
        killed = sum(1 for c in codes.values() if c not in (0, None, 33, 34))
        n = len(codes)
        total_killed += killed
        total += n
        survivors += [name for name, c in codes.items() if c in (0, 33)]
        print(f"  {module:<18} {killed:5d} / {n:5d} killed  ({100.0 * killed / n if n else 100.0:5.1f} %)")
    print(f"  {'all':<18} {total_killed:5d} / {total:5d} killed  "
          f"({100.0 * total_killed / total if total else 0:5.1f} %)")
    print(f"\nsurviving mutants ({len(survivors)}):")
    for name in survivors:
        print(f"  {name}")
        if args.show_diffs:
            diff = subprocess.run([*mutmut, "show", name], cwd=args.workdir, capture_output=True, text=True).stdout
            print("    " + diff.replace("\n", "\n    "))
    return 0


if __name__ == "__main__":
    sys.exit(main())
