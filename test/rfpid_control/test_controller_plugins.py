"""The controller-plug-in interface (rfpid_control.controller_plugins): discovery through real entry
points, the checks of a plug-in and of every output of its laws, and flights a plug-in breaks —
headless and on the batch engine, which must fail them with the same line at the same tick."""

from __future__ import annotations

import math

import pytest
from fake_plugins import installed_in

from rfpid_common.config_files import ConfigFileError, default_config_dir
from rfpid_common.parameter_spec import ConfigError, ParamSpec
from rfpid_common.state_estimate import StateEstimate
from rfpid_control import controller_plugins as cp
from rfpid_control.controller_plugins import (
    ControlLaw,
    ControllerPlugin,
    LawContext,
    PluginError,
    check_plugin,
)
from rfpid_control.position_loop import AttitudeSetpoint, PositionLoopConfig
from rfpid_experiments.batch_engine import fly_setups
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop

EST = StateEstimate(1.25, (0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def _law(**kw) -> ControlLaw:
    return ControlLaw(build=lambda c: None, **kw)


# ----------------------------------------------------------------------------- what is installed
def test_ours_and_the_example_are_found_through_the_entry_points_with_their_origin():
    found = cp.installed()
    assert {"cascade", "se3", "pd_ff"} <= set(found)
    assert (found["cascade"].origin, found["se3"].origin) == ("rfpid_control", "rfpid_control")
    assert (found["pd_ff"].origin, found["pd_ff"].version) == ("rfpid-example-controller", "0.1.0")
    assert all(e.error is None for e in found.values())
    assert cp.plugin("cascade").law("position").gain_sources == ("pid", "fpid", "rfpid")
    assert cp.plugin("pd_ff").attitude is None and cp.plugin("pd_ff").position.batch is not None
    # A loop declares the parameters of every law it can fly.
    assert {"se3.kx_per_s2", "pd_ff.kp_per_s2"} <= {s.name for s in cp.loop_specs("position")}
    assert "pd_ff.kp_per_s2" not in {s.name for s in cp.loop_specs("attitude")}


def test_a_law_the_loop_cannot_fly_is_refused_on_the_law_parameter():
    with pytest.raises(ConfigError) as err:
        cp.law_of("attitude", "pd_ff")
    assert err.value.key == "law" and str(err.value).startswith("law: plug-in pd_ff has no attitude law (attitude "
                                                                "laws installed: cascade, indi, se3)")
    with pytest.raises(ConfigError, match=r"^law: plug-in lqr: not installed \(installed: cascade, "):
        cp.law_of("position", "lqr")
    with pytest.raises(ConfigError, match=r"^law: pd_ff has no scheduled gains; set controller: pid \(got "
                                          r"controller: rfpid\)$"):
        cp.law_of("position", "pd_ff", "rfpid")


# ----------------------------------------------------------------------------- a plug-in's declaration
@pytest.mark.parametrize("plugin, message", [
    ({"name": "x"}, "plug-in x: the entry point gives a dict, not a ControllerPlugin"),
    (ControllerPlugin("x", 2, position=_law()), "plug-in x: api_version 2; this RFPID speaks 1"),
    (ControllerPlugin("y", 1, position=_law()), "plug-in x: its name 'y' must equal the entry-point name"),
    (ControllerPlugin("x", 1), "plug-in x: gives neither a position law nor an attitude law"),
    (ControllerPlugin("x", 1, position=ControlLaw(build=3)), "plug-in x: its position law must be a ControlLaw "
                                                             "with a callable build"),
    (ControllerPlugin("x", 1, attitude=_law(specs=(ParamSpec("kp", 1.0, ""),))),
     "plug-in x: attitude parameter 'kp' must be a ParamSpec named x.<parameter>"),
    (ControllerPlugin("x", 1, position=_law(specs=(ParamSpec("x.kp", -1.0, "", lo=0.0),))),
     "plug-in x: position parameter x.kp: its default is refused by its own spec: x.kp: must be in [0, inf)"),
    (ControllerPlugin("x", 1, position=_law(specs=(ParamSpec("x.kp", 1.0, ""),) * 2)),
     "plug-in x: position parameters declared twice"),
    (ControllerPlugin("x", 1, position=_law(telemetry=("a", "a"))),
     "plug-in x: position telemetry names must be distinct non-empty strings"),
    (ControllerPlugin("x", 1, position=_law(gain_sources=("lqr",))),
     "plug-in x: position gain_sources must be some of pid, fpid, rfpid"),
    (ControllerPlugin("x", 1, attitude=_law(reads=("gps",))),
     "plug-in x: attitude reads must be a tuple of some of imu, rotor_speeds"),
])
def test_a_plugin_that_does_not_keep_the_interface_is_refused_in_one_line(plugin, message):
    with pytest.raises(PluginError) as err:
        check_plugin("x", plugin)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_broken_distributions_are_listed_with_their_reason_and_refused_when_chosen(tmp_path):
    with installed_in(tmp_path / "site"):
        found = cp.installed()
        assert found["raises_late"].error is None and found["raises_late"].origin == "rfpid_fake_plugins"
        assert found["broken_import"].error == (
            "plug-in broken_import: cannot be loaded (rfpid_no_such_module:PLUGIN): "
            "ModuleNotFoundError: No module named 'rfpid_no_such_module'")
        assert found["not_a_plugin"].error == ("plug-in not_a_plugin: the entry point gives a dict, "
                                               "not a ControllerPlugin")
        assert found["bad_spec"].error.startswith("plug-in bad_spec: position parameter 'kp' must be a ParamSpec")
        assert found["old_api"].error == "plug-in old_api: api_version 0; this RFPID speaks 1"
        with pytest.raises(ConfigError) as err:
            cp.law_of("position", "broken_import")
        assert err.value.key == "law" and "ModuleNotFoundError" in str(err.value)
        # The working ones go on working beside them.
        assert cp.plugin("pd_ff").name == "pd_ff"
        with pytest.raises(ConfigFileError, match=r"^controller: plug-in old_api: api_version 0"):
            load_run_setup(default_config_dir(), "figure8", "old_api")
    assert "raises_late" not in cp.installed()


# ----------------------------------------------------------------------------- a law's outputs
class _Returns:
    def __init__(self, out):
        self.out = out

    def update(self, est, arg):
        if isinstance(self.out, Exception):
            raise self.out
        return self.out

    def reset(self):
        pass


def _checked(loop, out, telemetry=()):
    return cp.CheckedLaw("x", loop, _Returns(out), telemetry)


@pytest.mark.parametrize("loop, out, message", [
    ("position", KeyError("kp"), "plug-in x: position law: update raised KeyError: 'kp'"),
    ("position", (1.0, 2.0, 3.0), "plug-in x: position law: update returned (1.0, 2.0, 3.0), not an AttitudeSetpoint "
                                  "(quaternion_wxyz: 4 numbers, thrust_n: a number) at t=1.250 s"),
    ("position", AttitudeSetpoint((1.0, 0.0, 0.0), 9.8), "plug-in x: position law: update returned "
                                                          "AttitudeSetpo... thrust_n=9.8), not an AttitudeSetpoint"),
    ("position", AttitudeSetpoint((1.0, 0.0, 0.0, 0.0), math.inf),
     "plug-in x: position law: update returned a non-finite setpoint [1.0, 0.0, 0.0, 0.0, inf] at t=1.250 s"),
    ("attitude", [1.0, 2.0, 3.0], "plug-in x: attitude law: update returned [1.0, 2.0, 3.0], not four rotor speeds "
                                  "at t=1.250 s"),
    ("attitude", "abcd", "plug-in x: attitude law: update returned 'abcd', not four rotor speeds"),
    ("attitude", [1.0, math.nan, 3.0, 4.0], "plug-in x: attitude law: update returned non-finite rotor speeds "
                                            "[1.0, nan, 3.0, 4.0] at t=1.250 s"),
])
def test_every_output_is_checked_and_a_bad_one_is_one_line_naming_the_plugin(loop, out, message):
    with pytest.raises(PluginError) as err:
        _checked(loop, out).update(EST, None)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_good_outputs_pass_as_the_loops_types_and_telemetry_is_checked_against_its_names():
    sp = _checked("position", type("Sp", (), {"quaternion_wxyz": (1, 0, 0, 0), "thrust_n": 9})()).update(EST, None)
    assert type(sp) is AttitudeSetpoint and sp.quaternion_wxyz == (1.0, 0.0, 0.0, 0.0) and sp.thrust_n == 9.0
    assert _checked("attitude", (1, 2, 3, 4)).update(EST, None) == [1.0, 2.0, 3.0, 4.0]
    law = _checked("position", None, ("a", "b"))
    law.law.telemetry = lambda: [1.0]
    with pytest.raises(PluginError, match=r"^plug-in x: position law: telemetry returned \[1.0\], not 2 numbers "
                                          r"\(a, b\)$"):
        law.telemetry()
    assert _checked("position", None).telemetry() == []
    assert _checked("position", None).apply_params(None) is False   # no apply_params: parameters fixed for the run


def test_a_law_is_built_from_its_context_behind_the_checks():
    from rfpid_example_controller.pd_ff import PdFfLaw

    from rfpid_common.quadrotor_params import QuadrotorParams

    values = {"pd_ff.kp_per_s2": [1.0, 2.0, 3.0], "pd_ff.kd_per_s": [4.0, 5.0, 6.0], "pd_ff.drag_compensation": False}
    context = LawContext("pd_ff", "position", values, PositionLoopConfig.from_params({}),
                         QuadrotorParams.from_params({}), 0.02, 7)
    law = cp.build_law("position", context)
    assert isinstance(law, cp.CheckedLaw) and isinstance(law.law, PdFfLaw) and law.name == "pd_ff"
    assert law.rows.params[0, :6].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert law.telemetry_names == ("a_cmd.x", "a_cmd.y", "a_cmd.z")
    with pytest.raises(ConfigError, match="^law: pd_ff has no scheduled gains"):
        cp.build_law("position", context, "fpid")


# ----------------------------------------------------------------------------- flights a plug-in breaks
def _fly_both(controller: str, seeds=(0, 1), duration_s=1.0):
    setups = [load_run_setup(default_config_dir(), "figure8", controller, seed=s, duration_s=duration_s)
              for s in seeds]
    return [ClosedLoop(s).run() for s in setups], fly_setups(setups)


@pytest.mark.parametrize("controller, status, ticks", [
    ("raises_late", "plug-in raises_late: position law: update raised RuntimeError: boom", 125),
    ("wrong_shape", "plug-in wrong_shape: position law: update returned (1, 2, 3), not an AttitudeSetpoint "
                    "(quaternion_wxyz: 4 numbers, thrust_n: a number) at t=0.200 s", 50),
    ("nan_attitude", "plug-in nan_attitude: attitude law: update returned non-finite rotor speeds "
                     "[nan, nan, nan, nan] at t=0.300 s", 75),
    ("unbuildable", "plug-in unbuildable: building its position law raised ValueError: no gains", 0),
])
def test_a_flight_the_plugin_breaks_fails_with_its_line_null_metrics_and_the_ticks_before_kept(
        tmp_path, controller, status, ticks):
    """Headless and batch engine alike: over rows (raises_late, unbuildable) and flown alone by the
    batch engine (wrong_shape, nan_attitude: no form over rows). The tick the law broke on is not
    logged, every earlier one is."""
    with installed_in(tmp_path / "site"):
        scalar, batch = _fly_both(controller)
    for r in scalar + batch:
        assert r.status == status and r.metrics == {} and len(r.samples.t_s) == ticks
        assert all(v is None for k, v in r.summary().items() if k.endswith("_m") or k.endswith("_radps"))
    for a, b in zip(scalar, batch):
        assert (a.samples.position_m == b.samples.position_m).all()


def test_the_batch_engine_fails_only_the_rows_whose_output_is_not_finite(tmp_path):
    with installed_in(tmp_path / "site"):
        scalar, batch = _fly_both("nan_odd_seeds", seeds=(0, 1, 2, 3))
    line = ("plug-in nan_odd_seeds: attitude law: update returned non-finite rotor speeds [nan, nan, nan, nan] "
            "at t=0.300 s")
    assert [r.status for r in batch] == ["ok", line, "ok", line] == [r.status for r in scalar]
    for a, b in zip(scalar, batch):
        assert len(a.samples.t_s) == len(b.samples.t_s) and (a.samples.position_m == b.samples.position_m).all()
        assert a.metrics == b.metrics


def test_a_variant_of_variants_yaml_flies_a_plugin_law_with_its_parameters_checked_in_its_file(tmp_path):
    import shutil

    import yaml

    from rfpid_experiments.headless_run import run_flight

    config = tmp_path / "config"
    shutil.copytree(default_config_dir(), config)
    variants = yaml.safe_load((config / "variants.yaml").read_text())
    variants["pd_ff_soft"] = {"controller": "pid", "overrides": {"position_loop": {
        "law": "pd_ff", "pd_ff.kp_per_s2": [2.0, 2.0, 4.0], "pd_ff.drag_compensation": False}}}
    (config / "variants.yaml").write_text(yaml.safe_dump(variants))
    setup = load_run_setup(config, "figure8", "pd_ff_soft", duration_s=1.0)
    assert setup.position.law == "pd_ff" and setup.position_values["pd_ff.kp_per_s2"] == (2.0, 2.0, 4.0)
    assert setup.position_values["pd_ff.kd_per_s"] == (6.0, 6.0, 8.0)          # the plug-in's default
    assert run_flight(config, "figure8", "pd_ff_soft", duration_s=1.0).status == "ok"
    variants["pd_ff_soft"]["overrides"]["position_loop"]["pd_ff.kp_per_s2"] = [2.0, -1.0, 4.0]
    (config / "variants.yaml").write_text(yaml.safe_dump(variants))
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(config, "figure8", "pd_ff_soft", duration_s=1.0)
    assert "variants.yaml (variant pd_ff_soft)" in str(err.value) and "pd_ff.kp_per_s2[1]" in str(err.value)


def test_a_law_that_reads_the_imu_and_rotor_speeds_gets_the_plants_values_of_each_tick_headless(tmp_path):
    """Measured: the specific force and rotor speeds the plant node publishes at that tick; by hand at
    rest on the ground (tick 0): +g up, rotors stopped. The batch engine flies it alone, the same."""
    with installed_in(tmp_path / "site"):
        setup = load_run_setup(default_config_dir(), "figure8", "reads_both", duration_s=0.2)
        loop = ClosedLoop(setup)
        result = loop.run()
        (batch,) = fly_setups([setup])
    seen = loop.attitude_loop.law.seen
    assert result.status == batch.status == "ok" and len(seen) == 51
    assert seen[0] == (0.0, 0.0, 9.81, 0.0, 0.0, 0.0, 0.0)
    assert seen[30][3:] != (0.0, 0.0, 0.0, 0.0) and (result.samples.position_m == batch.samples.position_m).all()


def test_a_fixed_parameter_must_be_one_of_the_laws_own():
    law = cp.ControlLaw(build=lambda c: None, specs=(ParamSpec("mine.k", 1.0, "k", lo=0.0),), fixed=("mine.other",))
    with pytest.raises(cp.PluginError, match=r"plug-in mine: position fixed must be a tuple of its own parameters"):
        cp.check_plugin("mine", cp.ControllerPlugin("mine", cp.API_VERSION, position=law))
    ok = cp.ControlLaw(build=lambda c: None, specs=(ParamSpec("mine.k", 1.0, "k", lo=0.0),), fixed=("mine.k",))
    checked = cp.check_plugin("mine", cp.ControllerPlugin("mine", cp.API_VERSION, position=ok))
    assert checked.position.fixed == ("mine.k",)
