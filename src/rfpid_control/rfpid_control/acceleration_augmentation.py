"""A base position law flown with a corrected reference acceleration: how ``l1`` and ``indi`` augment a law.

Both adaptive position laws estimate the acceleration d̂ that the vehicle's model does not explain
and cancel it (L1: :mod:`rfpid_control.l1_adaptation`; INDI: :mod:`rfpid_control.indi_position_law`).
In a position law that feeds the reference acceleration forward, the wanted acceleration is

    a_cmd = feedback(e_x, e_v) + a_ref          (SE(3): Lee eq. 12; the cascade with acceleration_feedforward)

so cancelling d̂ is flying the base law with a_ref − d̂; its bounds (acceleration, tilt, thrust)
then hold for the corrected command too, and the base law's arithmetic is not written again. The
base law is an installed position law (``cascade`` or ``se3``) built from the same loop parameters,
so its gains are its own parameters (the cascade's ``position_kp``, …; SE(3)'s ``se3.*``).

:class:`AugmentedPositionLaw` is one vehicle (the nodes, the headless loop);
:class:`BatchAugmentedPositionLaw` is N rows of one base law (the batch engine).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from rfpid_common.parameter_spec import ConfigError
from rfpid_control.controller_plugins import LawContext, law_of
from rfpid_control.position_loop import AttitudeSetpoint, BatchReference


@dataclasses.dataclass(frozen=True)
class ShiftedReference:
    """A reference sample with its acceleration replaced (what the base law reads)."""

    position_m: Any
    velocity_mps: Any
    acceleration_mps2: Any
    yaw_rad: float
    yaw_rate_radps: float = 0.0


def base_context(context: LawContext, base_law: str) -> LawContext:
    """The context the base law is built from: the same loop parameters under the base law's name.
    The cascade feeds the reference acceleration forward only with ``acceleration_feedforward``,
    so a correction through it needs that on (ConfigError naming the key otherwise)."""
    if base_law == "cascade" and not context.config.acceleration_feedforward:
        raise ConfigError("acceleration_feedforward", f"law {context.name} corrects the reference acceleration, "
                          f"which {context.name}.base_law: cascade uses only with acceleration_feedforward: true")
    return dataclasses.replace(context, name=base_law)


def build_base(context: LawContext, base_law: str) -> Any:
    """The base position law ``base_law`` built for ``context`` (one vehicle)."""
    return law_of("position", base_law).build(base_context(context, base_law))


def build_base_rows(contexts, base_law: str) -> Any:
    """The base position law ``base_law`` over the rows of ``contexts``."""
    return law_of("position", base_law).batch([base_context(c, base_law) for c in contexts])


class AugmentedPositionLaw:
    """One vehicle: ``estimate.offset(est, measured)`` gives d̂ (1, 3) [m/s², world ENU]; the base law
    flies the reference with a_ref − d̂; ``estimate.flown(thrust_n)`` (if it has one) is told the
    thrust the base law then commanded. Position-law interface of rfpid_control.controller_plugins."""

    def __init__(self, base: Any, estimate: Any, base_law: str):
        self.base, self.estimate, self.base_law = base, estimate, base_law

    def update(self, est, ref, measured=None) -> AttitudeSetpoint:
        d = self.estimate.offset(est, measured)
        shifted = ShiftedReference(ref.position_m, ref.velocity_mps, np.asarray(ref.acceleration_mps2) - d[0],
                                   ref.yaw_rad, getattr(ref, "yaw_rate_radps", 0.0))
        sp = self.base.update(est, shifted)
        flown = getattr(self.estimate, "flown", None)
        if flown is not None:
            flown(sp.thrust_n)
        return sp

    def reset(self) -> None:
        self.base.reset()
        self.estimate.reset()

    def telemetry(self) -> list[float]:
        return self.estimate.telemetry()

    def apply_params(self, context: LawContext) -> None:
        """New base-law parameters (if the base law takes them at run time) and a new estimate configuration."""
        apply = getattr(self.base, "apply_params", None)
        if apply is not None:
            apply(base_context(context, self.base_law))
        self.estimate.configure_from(context)


class BatchAugmentedPositionLaw:
    """N rows of one base law, each flown with a_ref − d̂ of its row (``estimate`` over the same rows:
    ``offset_of(est, measured)``, and ``flown(thrust_n)`` if it has one)."""

    def __init__(self, base: Any, estimate: Any):
        self.base, self.estimate = base, estimate

    def update(self, est, ref: BatchReference, measured=None):
        d = self.estimate.offset_of(est, measured)
        sp = self.base.update(est, dataclasses.replace(ref, acceleration_mps2=ref.acceleration_mps2 - d))
        flown = getattr(self.estimate, "flown", None)
        if flown is not None:
            flown(sp.thrust_n)
        return sp

    def take(self, index: np.ndarray) -> None:
        self.base.take(index)
        self.estimate.take(index)

    def reset(self) -> None:
        self.base.reset()
        self.estimate.reset()
