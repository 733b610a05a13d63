"""The project's own laws as controller plug-ins (interface version 1, :mod:`rfpid_control.controller_plugins`).

Registered in the ``rfpid.controllers`` entry-point group by ``rfpid_control``'s setup.py, exactly as
a plug-in outside the tree registers itself, so the nodes, the headless loop and the batch engine
reach ours by the same path as anyone's:

- ``cascade``: the paper's cascade, position P → velocity PID (eq. 10–14) and attitude P → rate
  PID → mixing (eq. 15–16); the only law FPID and RFPID schedule (gain sources pid, fpid,
  rfpid). Its gains and limits are the loops' own unprefixed parameters (``position_kp``, …,
  the paper's names), so it declares no ``cascade.*`` parameters.
- ``se3``: the geometric controller of Lee, Leok and McClamroch (2010) in both loops
  (:mod:`rfpid_control.se3_control`), gains ``se3.*``; gain source pid only.
- ``indi``: incremental nonlinear dynamic inversion in both loops: the angular acceleration from
  the measured rotor speeds and filtered body rates (Smeur, Chu and de Croon 2016,
  :mod:`rfpid_control.indi_attitude_law`), and the linear acceleration from the accelerometer on
  top of SE(3)'s PD + feed-forward (Tal and Karaman 2021, :mod:`rfpid_control.indi_position_law`).
- ``l1``: L1 adaptive augmentation (Wu et al. 2023, :mod:`rfpid_control.l1_adaptation`) of the
  cascade with feed-forward or of SE(3) (``l1.base_law``); a position law only.
"""

from __future__ import annotations

from rfpid_control import indi_position_law
from rfpid_control.acceleration_augmentation import (
    AugmentedPositionLaw,
    BatchAugmentedPositionLaw,
    build_base,
    build_base_rows,
)
from rfpid_control.attitude_loop import AttitudeLoop, BatchAttitudeLoop
from rfpid_control.controller_plugins import API_VERSION, GAIN_SOURCES, ControlLaw, ControllerPlugin
from rfpid_control.indi_attitude_law import FILTER_SPECS, BatchIndiAttitudeLaw, IndiAttitudeLaw, IndiFilter
from rfpid_control.l1_adaptation import SPECS as L1_SPECS
from rfpid_control.l1_adaptation import BatchL1Adaptation, L1Adaptation, L1Config
from rfpid_control.position_loop import BatchPositionLoop, PositionLoop
from rfpid_control.se3_attitude_law import ATTITUDE_SPECS, BatchSe3AttitudeLaw, Se3AttitudeGains, Se3AttitudeLaw
from rfpid_control.se3_position_law import POSITION_SPECS, BatchSe3PositionLaw, Se3PositionGains, Se3PositionLaw


def _columns(contexts):
    return [c.config for c in contexts], [c.airframe for c in contexts], contexts[0].dt_s


CASCADE = ControllerPlugin(
    name="cascade", api_version=API_VERSION,
    description="the paper's cascade PID (eq. 10-16); FPID and RFPID schedule its position-loop gains",
    position=ControlLaw(
        build=lambda c: PositionLoop(c.config, c.airframe, c.dt_s),
        batch=lambda cs: BatchPositionLoop(*_columns(cs)),
        gain_sources=GAIN_SOURCES,
        description="position P -> velocity PID, eq. (10)-(14)"),
    attitude=ControlLaw(
        build=lambda c: AttitudeLoop(c.config, c.airframe, c.dt_s),
        batch=lambda cs: BatchAttitudeLoop(*_columns(cs)),
        description="attitude P -> rate PID -> X-quad mixing, eq. (15)-(16)"),
)

def _se3_law(law, rows, gains, specs, description: str) -> ControlLaw:
    """One loop's SE(3) law: its class for one vehicle and over rows, with its ``se3.*`` gains."""
    return ControlLaw(
        build=lambda c: law(c.config, gains.from_params(c.values), c.airframe, c.dt_s),
        batch=lambda cs: rows([c.config for c in cs], [gains.from_params(c.values) for c in cs],
                              [c.airframe for c in cs], cs[0].dt_s),
        specs=specs, description=description)


SE3 = ControllerPlugin(
    name="se3", api_version=API_VERSION,
    description="geometric tracking control on SE(3), Lee, Leok and McClamroch 2010",
    position=_se3_law(Se3PositionLaw, BatchSe3PositionLaw, Se3PositionGains, POSITION_SPECS,
                      "Lee eq. (12)-(15) with the cascade's acceleration and tilt limits"),
    attitude=_se3_law(Se3AttitudeLaw, BatchSe3AttitudeLaw, Se3AttitudeGains, ATTITUDE_SPECS,
                      "Lee eq. (10)-(11), (16) with Omega_d = 0"),
)


_XYZ = ("x", "y", "z")


def _indi_position(c):
    indi, base = indi_position_law.position_config(c.values)
    return AugmentedPositionLaw(build_base(c, base), indi_position_law.IndiAcceleration(indi, c.airframe, c.dt_s),
                                base)


def _indi_position_rows(cs):
    configs = [indi_position_law.position_config(c.values) for c in cs]
    return BatchAugmentedPositionLaw(
        build_base_rows(cs, configs[0][1]),
        indi_position_law.BatchIndiAcceleration([f for f, _ in configs], [c.airframe for c in cs], cs[0].dt_s))


INDI = ControllerPlugin(
    name="indi", api_version=API_VERSION,
    description="incremental nonlinear dynamic inversion: Smeur, Chu, de Croon 2016 (attitude); Tal, Karaman "
                "2021 (position, on SE(3)'s PD + feed-forward)",
    position=ControlLaw(
        build=_indi_position, batch=_indi_position_rows, specs=indi_position_law.SPECS, reads=("imu", "rotor_speeds"),
        fixed=("indi.base_law",), batch_key=lambda c: indi_position_law.position_config(c.values)[1],
        telemetry=tuple(f"d_hat.{a}" for a in _XYZ),
        description="Tal and Karaman eq. (28): the base law's reference acceleration less the filtered "
                    "unexplained acceleration"),
    attitude=ControlLaw(
        build=lambda c: IndiAttitudeLaw(c.config, IndiFilter.from_params(c.values), c.airframe, c.dt_s),
        batch=lambda cs: BatchIndiAttitudeLaw([c.config for c in cs], [IndiFilter.from_params(c.values) for c in cs],
                                              [c.airframe for c in cs], cs[0].dt_s),
        specs=FILTER_SPECS, reads=("rotor_speeds",), telemetry=tuple(f"omega_dot_f.{a}" for a in _XYZ),
        description="Smeur et al. eq. (9)-(14): tau = tau_f + J (nu - Omega_dot_f), the cascade's gains"),
)


def _l1_position(c):
    config = L1Config.from_params(c.values)
    return AugmentedPositionLaw(build_base(c, config.base_law), L1Adaptation(config, c.airframe, c.dt_s),
                                config.base_law)


def _l1_rows(cs):
    configs = [L1Config.from_params(c.values) for c in cs]
    return BatchAugmentedPositionLaw(build_base_rows(cs, configs[0].base_law),
                                     BatchL1Adaptation(configs, [c.airframe for c in cs], cs[0].dt_s))


L1 = ControllerPlugin(
    name="l1", api_version=API_VERSION,
    description="L1 adaptive augmentation (Wu et al. 2023, L1Quad) of the cascade with feed-forward or of SE(3)",
    position=ControlLaw(
        build=_l1_position, batch=_l1_rows, batch_key=lambda c: L1Config.from_params(c.values).base_law,
        specs=L1_SPECS, fixed=("l1.base_law",),
        telemetry=tuple(f"sigma_hat.{a}" for a in _XYZ) + tuple(f"u_ad.{a}" for a in _XYZ),
        description="the base law's reference acceleration less the low-passed piecewise-constant estimate"),
)
