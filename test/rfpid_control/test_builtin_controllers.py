"""Our laws are registered as plug-ins the way anyone's are (rfpid_control.builtin_controllers):
entry points of the rfpid_control distribution, found by the registry, each building the law of
its module from a context, over rows too."""

from __future__ import annotations

from importlib import metadata

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_control import builtin_controllers
from rfpid_control.attitude_loop import AttitudeLoop, AttitudeLoopConfig, BatchAttitudeLoop
from rfpid_control.controller_plugins import ENTRY_POINT_GROUP, LawContext, check_plugin, installed
from rfpid_control.position_loop import BatchPositionLoop, PositionLoop, PositionLoopConfig
from rfpid_control.se3_attitude_law import BatchSe3AttitudeLaw, Se3AttitudeGains, Se3AttitudeLaw
from rfpid_control.se3_position_law import BatchSe3PositionLaw, Se3PositionGains, Se3PositionLaw

AIR = QuadrotorParams.from_params({})


def test_rfpid_control_registers_its_four_laws_in_the_entry_point_group():
    eps = {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP) if ep.dist.metadata["Name"] ==
           "rfpid_control"}
    assert {n: ep.value for n, ep in eps.items()} == {"cascade": "rfpid_control.builtin_controllers:CASCADE",
                                                       "se3": "rfpid_control.builtin_controllers:SE3",
                                                       "indi": "rfpid_control.builtin_controllers:INDI",
                                                       "l1": "rfpid_control.builtin_controllers:L1"}
    assert installed()["cascade"].plugin is builtin_controllers.CASCADE
    for name in ("cascade", "se3", "indi", "l1"):
        plugin = getattr(builtin_controllers, name.upper())
        assert check_plugin(name, plugin) is plugin and installed()[name].plugin is plugin


def test_each_builds_the_law_of_its_module_with_the_contexts_parameters():
    pos = LawContext("se3", "position", {"se3.kx_per_s2": [1.0, 2.0, 3.0], "se3.kv_per_s": [4.0, 5.0, 6.0]},
                     PositionLoopConfig.from_params({}), AIR, 0.02)
    att = LawContext("se3", "attitude", {"se3.kr_per_s2": [7.0, 8.0, 9.0], "se3.kw_per_s": [1.5, 2.5, 3.5]},
                     AttitudeLoopConfig.from_params({}), AIR, 0.004)
    se3 = builtin_controllers.SE3
    law = se3.position.build(pos)
    assert isinstance(law, Se3PositionLaw) and law.gains == Se3PositionGains((1.0, 2.0, 3.0), (4.0, 5.0, 6.0))
    law = se3.attitude.build(att)
    assert isinstance(law, Se3AttitudeLaw) and law.gains == Se3AttitudeGains((7.0, 8.0, 9.0), (1.5, 2.5, 3.5))
    rows = se3.position.batch([pos, pos])
    assert isinstance(rows, BatchSe3PositionLaw) and rows.gains.tolist() == [[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]] * 2
    assert isinstance(se3.attitude.batch([att]), BatchSe3AttitudeLaw)
    cascade = builtin_controllers.CASCADE
    config = PositionLoopConfig.from_params({"position_kp": [1.0, 2.0, 3.0]})
    law = cascade.position.build(LawContext("cascade", "position", {}, config, AIR, 0.02))
    assert isinstance(law, PositionLoop) and law.config.position_kp == (1.0, 2.0, 3.0) and law.dt_s == 0.02
    rows = cascade.position.batch([LawContext("cascade", "position", {}, config, AIR, 0.02)] * 3)
    assert isinstance(rows, BatchPositionLoop) and rows.position_pid.kp.tolist() == [[1.0, 2.0, 3.0]] * 3
    assert isinstance(cascade.attitude.build(att), AttitudeLoop)
    assert isinstance(cascade.attitude.batch([att]), BatchAttitudeLoop)
    # Only the cascade has PID gains for FPID and RFPID to schedule.
    assert cascade.position.gain_sources == ("pid", "fpid", "rfpid") and se3.position.gain_sources == ("pid",)
