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
"""

from __future__ import annotations

from rfpid_control.attitude_loop import AttitudeLoop, BatchAttitudeLoop
from rfpid_control.controller_plugins import API_VERSION, GAIN_SOURCES, ControlLaw, ControllerPlugin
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
