"""Controller plug-ins that break the interface on purpose, installed for real: a distribution
(``*.dist-info`` with ``entry_points.txt``) and its module in a folder that :func:`installed_in`
puts on ``sys.path``, or that a child process gets through ``PYTHONPATH`` (:func:`write`).

Each misbehaving law wraps the cascade (so it flies until it breaks):

- ``raises_late``: its position law (also over rows) raises RuntimeError("boom") from t = 0.5 s;
- ``wrong_shape``: its position law returns a tuple (1, 2, 3) from t = 0.2 s;
- ``nan_attitude``: its attitude law returns NaN rotor speeds from t = 0.3 s;
- ``nan_odd_seeds``: its attitude law (also over rows) returns NaN from t = 0.3 s for odd
  initialisation seeds only;
- ``unbuildable``: building its position law (also over rows) raises ValueError("no gains");
- ``reads_both``: an attitude law that reads the IMU and the rotor speeds (the cascade's command plus
  1e-6 · a_z + 1e-9 · ϖ_i, so what it read moves the flight), its telemetry what it read;
- ``fixed_params``: an attitude law (the cascade's) with a parameter ``fixed_params.gain`` and no
  ``apply_params``, so the parameter is fixed for the run;
- ``broken_import``: its module does not exist; ``not_a_plugin``: the object is a dict;
  ``bad_spec``: a parameter not named ``bad_spec.*``; ``old_api``: api_version 0.
"""

from __future__ import annotations

import contextlib
import importlib
import sys
from pathlib import Path

MODULE = "rfpid_fake_plugins"
DIST = "rfpid_fake_plugins-0.0.7.dist-info"
ENTRY_POINTS = {
    "raises_late": f"{MODULE}:RAISES_LATE", "wrong_shape": f"{MODULE}:WRONG_SHAPE",
    "nan_attitude": f"{MODULE}:NAN_ATTITUDE", "nan_odd_seeds": f"{MODULE}:NAN_ODD_SEEDS",
    "unbuildable": f"{MODULE}:UNBUILDABLE", "reads_both": f"{MODULE}:READS_BOTH",
    "fixed_params": f"{MODULE}:FIXED_PARAMS",
    "broken_import": "rfpid_no_such_module:PLUGIN",
    "not_a_plugin": f"{MODULE}:NOT_A_PLUGIN", "bad_spec": f"{MODULE}:BAD_SPEC", "old_api": f"{MODULE}:OLD_API",
}

SOURCE = '''
import numpy as np
from rfpid_common.parameter_spec import ParamSpec
from rfpid_control.attitude_loop import AttitudeLoop, BatchAttitudeLoop
from rfpid_control.controller_plugins import ControlLaw, ControllerPlugin
from rfpid_control.position_loop import BatchPositionLoop, PositionLoop


class Late:
    """The cascade's position law until ``t_s``, then ``what(est)``."""
    def __init__(self, c, t_s, what):
        self.inner, self.t_s, self.what = PositionLoop(c.config, c.airframe, c.dt_s), t_s, what
    def update(self, est, ref):
        return self.what(est) if est.t_s >= self.t_s else self.inner.update(est, ref)
    def reset(self):
        self.inner.reset()


def boom(est):
    raise RuntimeError("boom")


class LateRows:
    """The cascade's position law over rows until ``t_s`` (its own clock: one period per update), then boom."""
    def __init__(self, cs, t_s):
        self.inner = BatchPositionLoop([c.config for c in cs], [c.airframe for c in cs], cs[0].dt_s)
        self.t, self.dt, self.t_s = 0.0, cs[0].dt_s, t_s
    def update(self, est, ref):
        if self.t >= self.t_s - 1e-9:
            raise RuntimeError("boom")
        self.t += self.dt
        return self.inner.update(est, ref)
    def take(self, index):
        self.inner.take(index)
    def reset(self):
        self.inner.reset()


class NanAttitude:
    def __init__(self, c, odd_only=False):
        self.inner = AttitudeLoop(c.config, c.airframe, c.dt_s)
        self.bad = not odd_only or c.seed % 2 == 1
    def update(self, est, sp):
        out = self.inner.update(est, sp)
        return [float("nan")] * 4 if self.bad and est.t_s >= 0.3 else out
    def reset(self):
        pass


class AttitudeLoopOnly:
    """The cascade's attitude law without its apply_params."""
    def __init__(self, c):
        self.inner = AttitudeLoop(c.config, c.airframe, c.dt_s)
    def update(self, est, sp):
        return self.inner.update(est, sp)
    def reset(self):
        self.inner.reset()


class NanAttitudeRows:
    def __init__(self, cs):
        self.inner = BatchAttitudeLoop([c.config for c in cs], [c.airframe for c in cs], cs[0].dt_s)
        self.odd = np.array([c.seed % 2 == 1 for c in cs])
        self.t = 0.0
        self.dt = cs[0].dt_s
    def update(self, est, sp):
        out = np.array(self.inner.update(est, sp))
        if self.t >= 0.3 - 1e-9:
            out[self.odd] = np.nan
        self.t += self.dt
        return out
    def take(self, index):
        self.inner.take(index)
        self.odd = self.odd[index]
    def reset(self):
        pass


def unbuildable(c):
    raise ValueError("no gains")


class ReadsBoth:
    def __init__(self, c):
        self.inner, self.seen = AttitudeLoop(c.config, c.airframe, c.dt_s), []
    def update(self, est, sp, measured):
        a, w = measured.specific_force_body_mps2, measured.rotor_speeds_radps
        self.seen.append((*a, *w))
        return [c + 1e-6 * a[2] + 1e-9 * w[i] for i, c in enumerate(self.inner.update(est, sp))]
    def telemetry(self):
        return list(self.seen[-1])
    def reset(self):
        self.inner.reset()


RAISES_LATE = ControllerPlugin("raises_late", 1, position=ControlLaw(build=lambda c: Late(c, 0.5, boom),
                                                                      batch=lambda cs: LateRows(cs, 0.5)))
WRONG_SHAPE = ControllerPlugin("wrong_shape", 1, position=ControlLaw(build=lambda c: Late(c, 0.2, lambda e: (1, 2, 3))))
NAN_ATTITUDE = ControllerPlugin("nan_attitude", 1, attitude=ControlLaw(build=NanAttitude))
NAN_ODD_SEEDS = ControllerPlugin("nan_odd_seeds", 1, attitude=ControlLaw(build=lambda c: NanAttitude(c, True),
                                                                          batch=NanAttitudeRows))
READS_BOTH = ControllerPlugin("reads_both", 1, attitude=ControlLaw(
    build=ReadsBoth, reads=("imu", "rotor_speeds"),
    telemetry=("a.x", "a.y", "a.z", "rotor_1", "rotor_2", "rotor_3", "rotor_4")))
FIXED_PARAMS = ControllerPlugin("fixed_params", 1, attitude=ControlLaw(
    build=AttitudeLoopOnly,
    specs=(ParamSpec("fixed_params.gain", 1.0, "a gain the law reads once", lo=0.0),)))
UNBUILDABLE = ControllerPlugin("unbuildable", 1, position=ControlLaw(build=unbuildable, batch=unbuildable))
NOT_A_PLUGIN = {"name": "not_a_plugin"}
BAD_SPEC = ControllerPlugin("bad_spec", 1, position=ControlLaw(build=unbuildable,
                                                               specs=(ParamSpec("kp", 1.0, "no prefix"),)))
OLD_API = ControllerPlugin("old_api", 0, position=ControlLaw(build=unbuildable))
'''


def write(folder: Path) -> Path:
    """The fake distribution in ``folder`` (created); returns the folder."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{MODULE}.py").write_text(SOURCE)
    dist = folder / DIST
    dist.mkdir(exist_ok=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: rfpid_fake_plugins\nVersion: 0.0.7\n")
    (dist / "entry_points.txt").write_text("[rfpid.controllers]\n" + "".join(f"{k} = {v}\n"
                                                                           for k, v in ENTRY_POINTS.items()))
    return folder


@contextlib.contextmanager
def installed_in(folder: Path):
    """The fake distribution on ``sys.path`` of this process for the block (the plug-in registry
    read again on entry and on exit)."""
    from rfpid_control import controller_plugins

    write(folder)
    sys.path.insert(0, str(folder))
    importlib.invalidate_caches()
    controller_plugins.installed.cache_clear()
    try:
        yield folder
    finally:
        sys.path.remove(str(folder))
        sys.modules.pop(MODULE, None)
        importlib.invalidate_caches()
        controller_plugins.installed.cache_clear()
