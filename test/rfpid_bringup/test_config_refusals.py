"""Issue #12, honest failures: bad configuration and bad arguments are refused up front.

Every refusal is one line on stderr naming the file (or the argument) and the key, exit status 2,
no traceback, before anything flies: for ``rfpid run``, ``rfpid launch`` and ``rfpid compare``
(this file) and for each node started alone (``test_node_alone_refusals.py``). Expected numbers
are worked out by hand from Table 2's airframe (config/uav.yaml).
"""

from __future__ import annotations

import math
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from obstacle_maps import WALLED_IN_GOAL

from rfpid_bringup.cli import main
from rfpid_common.config_files import ConfigFileError
from rfpid_common.parameter_spec import ConfigError
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.scenarios import available
from rfpid_experiments.variants import load_variants

# The shipped airframe by hand: c_T = 1.105e-5 N/(rad/s)^2, 1006.6 rad/s, 1.4 kg, g = 9.81 m/s^2.
MAX_THRUST_N = 4 * 1.105e-5 * 1006.6 ** 2          # 44.786 N, four rotors at their top speed
WEIGHT_N = 1.4 * 9.81                              # 13.734 N
MARGIN = 1.2                                       # the least thrust-to-weight ratio accepted



@pytest.fixture
def config_copy(tmp_path, config_dir):
    """A copy to damage; without config/tuned/, whose values would lay over a damaged controller.yaml."""
    dst = tmp_path / "config"
    shutil.copytree(config_dir, dst, ignore=shutil.ignore_patterns("tuned"))
    return dst


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new, 1))


def refused(capsys, *argv: str) -> str:
    """``rfpid argv`` in this process: exit 2 with one line on stderr (a traceback would raise here)."""
    code = main(list(argv))
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert code == 2, (code, captured.out, err)
    assert len(err.splitlines()) == 1, err
    return err


def refused_cli(*argv: str, timeout_s: float = 60.0) -> str:
    """``rfpid argv`` as a process: exit 2, one line, no traceback. A command that runs on instead
    (a flight of 1e12 s) is interrupted like Ctrl-C after ``timeout_s``, so it tears its nodes down."""
    proc = subprocess.Popen([sys.executable, "-m", "rfpid_bringup.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=60.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
        pytest.fail(f"rfpid {' '.join(argv)} was not refused: still running after {timeout_s:g} s")
    assert proc.returncode == 2, (proc.returncode, out, err)
    assert "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err
    return err.strip()


def has(line: str, *needles: str) -> None:
    for needle in needles:
        assert needle in line, (needle, line)


# ------------------------------------------------------------------ 1. file encoding, empty files, sections

def test_non_utf8_config_file_is_one_line_naming_it(capsys, config_copy):
    uav = config_copy / "uav.yaml"
    uav.write_bytes(b"# \xe9t\xe9 (Latin-1)\n" + uav.read_bytes())
    err = refused(capsys, "run", "--case", "figure8", "--config-dir", str(config_copy))
    has(err, str(uav), "UTF-8", "0xe9")


@pytest.mark.parametrize("text", ["", "# only a comment\n\n"])
def test_empty_config_file_is_refused(capsys, config_copy, text):
    (config_copy / "uav.yaml").write_text(text)
    err = refused(capsys, "run", "--case", "figure8", "--config-dir", str(config_copy))
    has(err, "uav.yaml", "empty file")


def test_unknown_node_section_is_refused_naming_file_and_section(capsys, config_copy):
    edit(config_copy / "uav.yaml", "\nplant:\n", "\nplnt:\n")
    err = refused(capsys, "run", "--case", "figure8", "--config-dir", str(config_copy))
    has(err, "uav.yaml", "plnt", "unknown node")


@pytest.fixture
def tuned_config_copy(tmp_path, config_dir):
    """A copy to damage, with its tuned files (which lay values over controller.yaml's)."""
    dst = tmp_path / "tuned_config"
    shutil.copytree(config_dir, dst)
    return dst


@pytest.mark.parametrize("controller, old, new, needles", [
    ("pid", "position_kp: [3.0, 3.0, 3.0]", 'position_kp: "fast"', ("position_kp", "must be a list")),
    ("rfpid", "k1_min: [-1.0, -0.2, -0.02]", "k1_min: [2.0, -0.2, -0.02]", ("k1_min",)),
])
def test_a_bad_value_in_a_file_is_refused_also_where_a_tuned_file_replaces_it(capsys, tuned_config_copy, controller,
                                                                               old, new, needles):
    """`position_kp: "fast"` in controller.yaml flew pid (the tuned file sets position_kp), and
    k1_min above k1_max flew rfpid: each file is now checked as a file, naming it."""
    edit(tuned_config_copy / "controller.yaml", old, new)
    tuned = (tuned_config_copy / "tuned").glob("*.yaml")
    assert any(needles[0] in path.read_text() for path in tuned)   # the tuned layer does set the key
    err = refused(capsys, "run", "--case", "figure8", "--controller", controller, "--duration", "0.1",
                  "--config-dir", str(tuned_config_copy))
    has(err, "controller.yaml", *needles)


# ------------------------------------------------------------------ 2. seeds, checked up front everywhere

def test_run_refuses_seeds_outside_the_nodes_range(capsys):
    has(refused(capsys, "run", "--case", "figure8", "--seed", "-1"), "seed", "-1")
    has(refused(capsys, "run", "--case", "figure8", "--seed", str(2**31)), "seed", str(2**31))
    has(refused(capsys, "run", "--case", "figure8", "--init-seed", "-1"), "init_seed")


def test_launch_refuses_seeds_before_any_node_starts(capsys, tmp_path):
    logs = tmp_path / "logs"
    common = ("--case", "figure8", "--no-record", "--log-dir", str(logs))
    has(refused(capsys, "launch", *common, "--seed", "-1"), "seed", "-1")
    has(refused(capsys, "launch", *common, "--seed", str(2**31)), "seed", str(2**31))
    # vehicle i flies seed + i: the second vehicle's 2^31 is out of the nodes' range
    has(refused(capsys, "launch", *common, "--seed", str(2**31 - 1), "--vehicles", "2"), "seed", str(2**31))
    has(refused(capsys, "launch", *common, "--seed", "0", "--init-seed", str(2**31 - 1), "--vehicles", "2"),
        "init_seed", str(2**31))
    assert not logs.exists()


def test_compare_refuses_every_seed_out_of_range_before_flying(capsys, tmp_path):
    out = tmp_path / "cmp"
    common = ("compare", "--cases", "figure8", "--controllers", "pid", "--duration", "0.1", "--workers", "1",
              "--out", str(out))
    has(refused(capsys, *common, "--first-seed", "-1", "--seeds", "1"), "first-seed", "-1")
    has(refused(capsys, *common, "--first-seed", str(2**31 - 1), "--seeds", "2"), "seed", str(2**31))
    assert not out.exists()   # nothing flown, nothing written


def test_compare_refuses_a_grid_too_large_at_once_naming_the_largest_that_fits(capsys, tmp_path):
    """`--seeds 10000000` printed nothing for a minute (it built ten million flights first): a grid
    above 100 000 headless (1 000 graph) flights is refused in one line, with the seeds that fit."""
    out = tmp_path / "cmp"
    common = ("compare", "--cases", "figure8", "--controllers", "pid", "--out", str(out))
    err = refused(capsys, *common, "--seeds", "10000000")
    has(err, "10,000,000 flights", "1 scenario(s) x 1 case(s) x 1 controller(s) x 10000000 seeds",
        "100,000 one headless compare", "--seeds 100000 at a time")
    err = refused(capsys, "compare", "--cases", "figure8", "saddle", "--controllers", "pid", "fpid", "rfpid",
                  "--seeds", "16667", "--out", str(out))   # 6 flights a seed: 100 002
    has(err, "100,002 flights", "--seeds 16666 at a time")
    has(refused(capsys, *common, "--seeds", "1001", "--graph"), "1,001 flights", "1,000 one graph compare",
        "--seeds 1000 at a time")
    assert not out.exists()


# ------------------------------------------------------------------ 3. domain ids

@pytest.mark.parametrize("domain", ["300", "-5", "150"])
def test_launch_refuses_an_invalid_domain_id(capsys, tmp_path, domain):
    err = refused(capsys, "launch", "--case", "figure8", "--no-record", "--domain-id", domain,
                  "--log-dir", str(tmp_path / "logs"))
    has(err, "domain", domain, "0-101", "215-232")


# ------------------------------------------------------------------ 4. output paths

def test_compare_refuses_an_output_folder_it_cannot_create(capsys):
    err = refused(capsys, "compare", "--cases", "figure8", "--controllers", "pid", "--seeds", "1",
                  "--duration", "0.1", "--out", "/dev/null/x")
    has(err, "out", "/dev/null/x")


def test_launch_refuses_a_recording_or_log_path_it_cannot_create(capsys, tmp_path):
    err = refused(capsys, "launch", "--case", "figure8", "--record", "/dev/null/x.mcap",
                  "--log-dir", str(tmp_path / "logs"))
    has(err, "record", "/dev/null/x.mcap")
    err = refused(capsys, "launch", "--case", "figure8", "--no-record", "--log-dir", "/dev/null/logs")
    has(err, "log", "/dev/null/logs")
    assert not (tmp_path / "logs").exists()


def test_launch_refuses_a_recording_that_is_a_folder(capsys, tmp_path):
    err = refused(capsys, "launch", "--case", "figure8", "--record", str(tmp_path), "--log-dir", str(tmp_path / "logs"))
    has(err, "record", str(tmp_path))


# ------------------------------------------------------------------ 5. durations have an upper bound

@pytest.mark.process
def test_run_refuses_a_duration_beyond_an_hour():
    has(refused_cli("run", "--case", "figure8", "--duration", "1e12"), "duration", "3600")


@pytest.mark.process
def test_compare_refuses_a_duration_beyond_an_hour(tmp_path):
    err = refused_cli("compare", "--cases", "figure8", "--controllers", "pid", "--seeds", "1", "--workers", "1",
                      "--duration", "1e12", "--out", str(tmp_path / "cmp"))
    has(err, "duration", "3600")
    assert not (tmp_path / "cmp").exists()


@pytest.mark.process
def test_launch_refuses_a_duration_beyond_an_hour(tmp_path):
    err = refused_cli("launch", "--case", "figure8", "--no-record", "--duration", "1e12",
                      "--log-dir", str(tmp_path / "logs"))
    has(err, "duration", "3600")


def test_a_route_longer_than_an_hour_is_refused_naming_its_key(config_copy):
    edit(config_copy / "routes.yaml", "duration_s: 20.0", "duration_s: 4000.0")   # the figure-8's
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(config_copy, "figure8", "pid")
    has(str(err.value), "routes.yaml", "figure8.duration_s", "3600")


def test_an_hour_is_still_accepted(config_dir):
    assert load_run_setup(config_dir, "figure8", "pid", duration_s=3600.0).duration_s == 3600.0


# ------------------------------------------------------------------ 6. an unreachable urban goal

@pytest.fixture
def walled_in(config_copy):
    (config_copy / "urban_obstacles.yaml").write_text(WALLED_IN_GOAL)
    return config_copy


def test_run_refuses_an_unreachable_urban_goal_naming_the_obstacles_file(capsys, walled_in):
    err = refused(capsys, "run", "--case", "urban", "--config-dir", str(walled_in))
    has(err, str(walled_in / "urban_obstacles.yaml"), "goal", "unreachable")


def test_launch_refuses_an_unreachable_urban_goal_before_starting_nodes(capsys, walled_in, tmp_path):
    err = refused(capsys, "launch", "--case", "urban", "--no-record", "--config-dir", str(walled_in),
                  "--log-dir", str(tmp_path / "logs"))
    has(err, str(walled_in / "urban_obstacles.yaml"), "unreachable")
    assert not (tmp_path / "logs").exists()


# ------------------------------------------------------------------ 7. vehicles that cannot hover, thrust bounds

def test_airframe_that_cannot_hover_is_refused():
    """Table 2's 15 kg: 44.79 N of thrust against 147.2 N of weight, a thrust-to-weight of 0.30."""
    with pytest.raises(ConfigError) as err:
        QuadrotorParams.from_params({"mass_kg": 15.0})
    assert err.value.key == "mass_kg"
    has(str(err.value), f"{MAX_THRUST_N / (15.0 * 9.81):.2f}", "1.2")


def test_thrust_to_weight_bound_sits_at_1_2():
    heaviest_kg = MAX_THRUST_N / (MARGIN * 9.81)            # 3.805 kg
    assert QuadrotorParams.from_params({"mass_kg": math.floor(heaviest_kg * 100) / 100}).mass_kg == 3.8
    with pytest.raises(ConfigError):
        QuadrotorParams.from_params({"mass_kg": math.ceil(heaviest_kg * 100) / 100})
    # a slower rotor limit refuses the same vehicle: 1.4 kg needs w_max >= sqrt(1.2 m g / (4 c_T)) = 610.3 rad/s
    slowest = math.sqrt(MARGIN * WEIGHT_N / (4 * 1.105e-5))
    QuadrotorParams.from_params({"rotor_speed_max_radps": math.ceil(slowest) + 0.0})
    with pytest.raises(ConfigError) as err:
        QuadrotorParams.from_params({"rotor_speed_max_radps": math.floor(slowest) + 0.0})
    assert err.value.key == "rotor_speed_max_radps"


def test_run_refuses_table2_mass_naming_file_and_key(capsys, config_copy):
    edit(config_copy / "uav.yaml", "mass_kg: 1.4", "mass_kg: 15.0")
    has(refused(capsys, "run", "--case", "figure8", "--config-dir", str(config_copy)), "uav.yaml", "mass_kg", "hover")


def test_true_vehicle_of_a_scenario_must_hover_too(config_dir):
    """mismatch.mass_factor makes the true vehicle heavier: 3 x 1.4 kg gives a thrust-to-weight of
    44.79 / 41.20 = 1.09; 2.5 x gives 1.30 (accepted). A dead rotor (fault.thrust_fraction 0) leaves
    3/4 of the thrust, 33.59 N: 2.0 x the mass (27.47 N) is 1.22, 2.1 x (28.84 N) is 1.16."""
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(config_dir, "figure8", "pid", overrides={"plant.mismatch.mass_factor": 3.0})
    has(str(err.value), "mismatch.mass_factor", f"{MAX_THRUST_N / (3.0 * WEIGHT_N):.2f}")
    load_run_setup(config_dir, "figure8", "pid", overrides={"plant.mismatch.mass_factor": 2.5})
    dead = {"plant.fault.rotor": 2, "plant.fault.thrust_fraction": 0.0}
    load_run_setup(config_dir, "figure8", "pid", overrides={**dead, "plant.mismatch.mass_factor": 2.0})
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(config_dir, "figure8", "pid", overrides={**dead, "plant.mismatch.mass_factor": 2.1})
    has(str(err.value), "mismatch.mass_factor", f"{0.75 * MAX_THRUST_N / (2.1 * WEIGHT_N):.2f}")


def test_scenario_file_with_a_vehicle_too_heavy_is_refused_naming_it(capsys, config_copy):
    path = config_copy / "scenarios" / "overloaded.yaml"
    path.write_text("description: four times the payload.\noverrides:\n  plant:\n    mismatch: {mass_factor: 4.0}\n")
    err = refused(capsys, "run", "--case", "figure8", "--scenario", "overloaded", "--config-dir", str(config_copy))
    has(err, str(path), "mismatch.mass_factor")


def test_thrust_min_above_max_is_refused(capsys, config_copy):
    edit(config_copy / "controller.yaml", "thrust_min_fraction: 0.05", "thrust_min_fraction: 0.95")
    err = refused(capsys, "run", "--case", "figure8", "--config-dir", str(config_copy))
    has(err, "controller.yaml", "thrust_min_fraction", "thrust_max_fraction")


def test_thrust_bounds_must_leave_room_to_hover(config_dir):
    """The position loop clips thrust to [min, max] x 44.79 N: max must reach 1.2 x the weight
    (fraction 0.368), min must stay below the weight (fraction 0.307)."""
    lowest_max = MARGIN * WEIGHT_N / MAX_THRUST_N
    highest_min = WEIGHT_N / MAX_THRUST_N
    for key, bad, good in (("thrust_max_fraction", math.floor(lowest_max * 100) / 100,
                            math.ceil(lowest_max * 100) / 100),
                           ("thrust_min_fraction", math.ceil(highest_min * 100) / 100,
                            math.floor(highest_min * 100) / 100)):
        load_run_setup(config_dir, "figure8", "pid", overrides={f"position_loop.{key}": good})
        with pytest.raises(ConfigFileError) as err:
            load_run_setup(config_dir, "figure8", "pid", overrides={f"position_loop.{key}": bad})
        has(str(err.value), key)


# ------------------------------------------------------------------ what ships stays accepted

def test_every_shipped_variant_and_scenario_is_accepted(config_dir):
    for name in load_variants(config_dir):
        load_run_setup(config_dir, "figure8", name)
    for scenario in available(config_dir):
        setup = load_run_setup(config_dir, "figure8", "rfpid", scenario=scenario)
        assert setup.scenario.name == scenario


def test_non_utf8_obstacle_and_rule_files_are_one_line_naming_them(tmp_path):
    """The obstacle map and the fuzzy rule base are read like every config file (no traceback)."""
    from rfpid_control.fuzzy_scheduler import load_rule_base
    from rfpid_trajectory.obstacles import load_obstacle_map

    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"boxes: []\n# caf\xe9\n")
    for load, key in ((load_obstacle_map, "urban.obstacles_file"), (load_rule_base, str(bad))):
        with pytest.raises(ConfigError) as err:
            load(bad)
        message = str(err.value)
        assert "\n" not in message and message.startswith(key) and "latin1.yaml" in message
        assert "not UTF-8 text (byte 0xe9 at offset 15;" in message


# ------------------------------------------------------------------ results that cannot fit on the disk
@pytest.mark.process
@pytest.mark.parametrize("argv, need", [
    ([], "270 flights need about 1.1 MB"),                      # 3 controllers x 3 routes x 30 seeds, ~4 KB each
    (["--graph", "--cases", "figure8", "--seeds", "2"], "6 flights need about 27.6 MB"),   # + 24 s recordings
])
def test_compare_refuses_results_that_cannot_fit_on_the_disk_of_out(tmp_path, argv, need):
    """A real 64 KiB tmpfs, mounted in a user and mount namespace of the command's own (no root)."""
    small = tmp_path / "small"
    small.mkdir()
    script = (f"mount -t tmpfs -o size=64k tmpfs {small} && exec {Path(sys.executable).with_name('rfpid')} compare "
              f"--out {small / 'cmp'} {' '.join(argv)}")
    proc = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c", script],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == (f"rfpid compare: error: out: the results of {need} in {small / 'cmp'}, which "
                                   f"has 0.1 MB free")
