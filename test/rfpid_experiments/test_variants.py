"""Controller variants as data (config/variants.yaml), the Python API's overrides, separate seed streams."""

from __future__ import annotations

import numpy as np
import pytest

import rfpid_experiments as rx
from rfpid_common.config_files import ConfigFileError
from rfpid_common.seed_streams import CONTROLLER_INIT, DISTURBANCE, stream_seed
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop
from rfpid_experiments.variants import load_variants

SHORT = 6.0


@pytest.fixture
def untuned_config(untuned_config_dir):
    """The shipped configuration without tuned files: variants fly controller.yaml's values."""
    return untuned_config_dir


def test_every_shipped_variant_flies_a_short_route(config_dir):
    for name in load_variants(config_dir):
        flight = rx.fly("figure8", name, seed=1, duration_s=3.0, config_dir=config_dir)
        assert flight.status == "ok", (name, flight.status)


def test_ff_variant_turns_feedforward_on_and_flies_closer(untuned_config):
    pid = load_run_setup(untuned_config, "figure8", "pid")
    ff = load_run_setup(untuned_config, "figure8", "pid_ff")
    assert (pid.position.velocity_feedforward, pid.position.acceleration_feedforward) == (False, False)
    assert (ff.position.velocity_feedforward, ff.position.acceleration_feedforward) == (True, True)
    assert ff.mode == "pid" and ff.controller == "pid_ff"
    rmse = {name: rx.fly("figure8", name, config_dir=untuned_config).summary["rmse_m"] for name in ("pid", "pid_ff")}
    assert rmse["pid_ff"] < 0.5 * rmse["pid"]   # the lag of a P position loop, v/kp, is mostly gone


def test_constant_jacobian_variant_uses_the_constant_and_skips_the_identifier(untuned_config):
    loop = ClosedLoop(load_run_setup(untuned_config, "urban", "rfpid_const_jacobian", duration_s=SHORT))
    assert loop.run().status == "ok"
    for net in loop.schedules["position"].rbf:
        assert net.config.jacobian_source == "constant"
        assert np.array_equal(net.weights, np.zeros_like(net.weights))   # never trained
    last = loop.schedules["position"].last
    assert all(info.rbf_jacobian == pytest.approx(0.1) for info in last)   # controller.yaml's constant_jacobian
    assert any(info.k1 != (0.0, 0.0, 0.0) for info in last)


def test_no_adaptation_variant_flies_exactly_its_fuzzy_base(untuned_config):
    frozen = rx.fly("urban", "rfpid_no_adaptation", seed=2, duration_s=SHORT, config_dir=untuned_config)
    fpid = rx.fly("urban", "fpid", seed=2, duration_s=SHORT, config_dir=untuned_config)
    assert np.array_equal(frozen.samples.position_m, fpid.samples.position_m)


def test_overrides_reach_the_flight_and_typos_are_refused_naming_them(untuned_config):
    base = rx.fly("figure8", "pid", duration_s=SHORT, config_dir=untuned_config)
    stiff = rx.fly("figure8", "pid", duration_s=SHORT, config_dir=untuned_config,
                   overrides={"position_loop.position_kp": [6.0, 6.0, 6.0]})
    assert stiff.summary["rmse_m"] < base.summary["rmse_m"]
    with pytest.raises(ConfigFileError, match=r"overrides: .*position_kpp"):
        rx.fly("figure8", "pid", config_dir=untuned_config, overrides={"position_loop.position_kpp": 1.0})
    with pytest.raises(ConfigFileError, match=r"overrides: .*max_tilt_rad"):
        rx.fly("figure8", "pid", config_dir=untuned_config, overrides={"position_loop.max_tilt_rad": 3.0})
    with pytest.raises(ConfigFileError, match=r"overrides: plnt.mass_kg"):
        rx.fly("figure8", "pid", config_dir=untuned_config, overrides={"plnt.mass_kg": 1.0})


def test_unknown_variant_lists_the_known_ones(untuned_config):
    with pytest.raises(ConfigFileError, match=r"unknown controller 'pdi' .*pid, fpid, rfpid"):
        load_run_setup(untuned_config, "figure8", "pdi")


@pytest.mark.parametrize("text, needle", [
    ("pid:\n  controller: pdi\n", "controller: must be one of"),
    ("pid:\n  controller: pid\n  overides: {}\n", "expected keys"),
    ("pid:\n  controller: pid\n  overrides: {plnt: {mass_kg: 1.0}}\n", "plnt: expected one of"),
    ("pid:\n  controller: pid\n  tune: {base: fpid}\n", "tune.base: unknown variant 'fpid'"),
    ("pid:\n  controller: pid\n  tune: {space: {position_loop.position_kp: {q: [1.0, 2.0]}}}\n",
     "unknown element group 'q'"),
    ("pid:\n  controller: pid\n  tune: {space: {position_loop.velocity_ki: [0.0, 2.0, log]}}\n",
     "low > 0 on a log scale"),
])
def test_a_bad_variants_file_is_one_line_naming_file_and_key(untuned_config, text, needle):
    (untuned_config / "variants.yaml").write_text(text)
    with pytest.raises(ConfigFileError) as err:
        load_variants(untuned_config)
    assert "variants.yaml" in str(err.value) and needle in str(err.value) and "\n" not in str(err.value)


def test_seed_streams_are_independent_children_of_a_seed_sequence():
    """By hand from numpy's SeedSequence: child k of SeedSequence(s) is SeedSequence(s, spawn_key=(k,))."""
    children = np.random.SeedSequence(7).spawn(3)
    for stream in (DISTURBANCE, CONTROLLER_INIT):
        expected = int(children[stream].generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
        assert stream_seed(7, stream) == expected
    assert stream_seed(7, DISTURBANCE) != stream_seed(7, CONTROLLER_INIT)


def test_seed_drives_the_drag_and_init_seed_the_rbf_centres_only(untuned_config):
    def parts(seed, init_seed):
        loop = ClosedLoop(load_run_setup(untuned_config, "figure8", "rfpid", seed, 2.0, init_seed=init_seed))
        drag = [loop.plant.drag.coefficient(t) for t in np.arange(0.0, 10.0, 1.0)]
        centres = np.concatenate([net.centres for net in loop.schedules["position"].rbf])
        return np.array(drag), centres

    drag_a, centres_a = parts(3, 3)
    drag_b, centres_b = parts(3, 8)       # only the controller initialisation changes
    drag_c, centres_c = parts(9, 3)       # only the disturbance changes
    assert np.array_equal(drag_a, drag_b) and not np.array_equal(centres_a, centres_b)
    assert np.array_equal(centres_a, centres_c) and not np.array_equal(drag_a, drag_c)
    assert np.all((drag_a >= 0.07) & (drag_a <= 0.075))


def test_pid_flight_does_not_depend_on_the_init_seed(untuned_config):
    a = rx.fly("figure8", "pid", seed=4, init_seed=0, duration_s=SHORT, config_dir=untuned_config)
    b = rx.fly("figure8", "pid", seed=4, init_seed=11, duration_s=SHORT, config_dir=untuned_config)
    assert np.array_equal(a.samples.position_m, b.samples.position_m)


def test_rfpid_without_compensation_flies_exactly_fpid_whatever_the_fuzzy_scaling(untuned_config):
    """With eta = 0 the compensation k1 stays 0, so RFPID's gains are FPID's: also when the fuzzy
    output scales (eq. 18) lift k0 above rbf.gain_max, the cap follows the scheduler's own maximum
    (a cap at 7 would clip RFPID's kp where FPID's is not clipped: 7 x 3 = 21 here)."""
    scaled = {"position_loop.fuzzy.kp_scale": 3.0, "position_loop.fuzzy.e_range_m": 0.5}
    fpid = rx.fly("urban", "fpid", seed=1, duration_s=SHORT, overrides=scaled, config_dir=untuned_config)
    rfpid = rx.fly("urban", "rfpid", seed=1, duration_s=SHORT, config_dir=untuned_config,
                   overrides={**scaled, "position_loop.rbf.eta_p": 0.0, "position_loop.rbf.eta_i": 0.0,
                              "position_loop.rbf.eta_d": 0.0})
    assert np.array_equal(rfpid.samples.position_m, fpid.samples.position_m)
    loop = ClosedLoop(load_run_setup(untuned_config, "urban", "rfpid", overrides=scaled))
    assert loop.schedules["position"].rbf[0].config.gain_max == (21.0, 1.0, 0.1)
