"""Mamdani fuzzy gain scheduler of the position-loop PID (FPID), paper §III.

Inputs are the position error ``e`` (m) and its rate ``ec`` (m/s). Eq. (18)
maps them to the fuzzy universe [-p, p] (p = 5) by dividing by
κ = q / p, with q = ``e_range_m`` or ``ec_range_mps``; values beyond ±q
saturate at the universe edge, ±inf included, and NaN raises ``ValueError``
naming the input (a NaN error is a fault upstream, not a zero error).
Defaults q_e = 2 m, q_ec = 2 m/s: tracking errors well under a metre then
span the Z to PM sets, and a take-off transient of metres saturates at "big". The
outputs kp0 [1/s], ki0 [1/s²], kd0 [-] come out on their fuzzy universes
[0, 7], [0, 1], [0, 0.1] and are multiplied by the output factors
``kp_scale``, ``ki_scale``, ``kd_scale`` (1.0 by default, so the universes are
the gains). The position PID turns metres of error into a velocity setpoint
(m/s), so kp0 of 1-3 1/s is the usual operating range.

Inference (§III.B-C): e has seven sets {NB, NM, NS, Z, PS, PM, PB}, ec three
{N, Z, P}, each output seven {ss, s, ms, m, mb, b, bb}: triangles inside, the
end sets shoulders reaching the universe edge (so saturated inputs are fully
"big" and end rules defuzzify near the range ends). A rule fires with
α = min(μ_e, μ_ec); each consequent set is clipped at α (min implication),
the clipped sets are joined by max, and the crisp gain is the centroid of
eq. (17), v = ∫x δ(x) dx / ∫δ(x) dx, by the trapezoid rule on a fixed grid of
``GRID_POINTS`` samples per output universe (within 1e-4 of each range of
scikit-fuzzy run on a fine grid; see test_fuzzy_scheduler.py). An empty
aggregate (impossible when the input sets cover their universes, which the
loader checks) gives the universe midpoint.

The inference is one compiled kernel over rows, ``fuzzy_infer_rows`` (numba):
:class:`BatchFuzzyGainScheduler` runs it on M rows (vehicles × axes, each with
its own scaling factors), :class:`FuzzyGainScheduler` on one. The grid sums of
eq. (17) are not formed by clipping every fired set at every grid point (the
table method). For each output, with A_k = max α over the rules naming set k,
the aggregate is δ(u) = max_k min(A_k, μ_k(u)), and by inclusion-exclusion

    max_k min(A_k, μ_k) = Σ_{T} (−1)^{|T|+1} min(min_{k∈T} A_k, min_{k∈T} μ_k)

over the sets T of output sets whose memberships overlap somewhere on the grid
("cliques": with the repository's rule base the single sets and adjacent pairs;
wider sets give triples too, still exact). Each term is
F_T(β) = Σ_g w_g min(β, f_T(u_g)) (and the same with w_g u_g) for the fixed
function f_T = min_{k∈T} μ_k on the grid: piecewise linear in β with knots at the
grid values of f_T, read from precomputed prefix sums. The piece of β is found
without a search: β·Q (Q a power of two) names a bucket, a table gives the number
of knots below the bucket and the (at most 2, usually) knots inside it, and
comparing β with those is exact. The sums equal the clip-and-max grid sums to
rounding (~1e-14 of each output, test_fuzzy_scheduler.py checks them against that
reference). A rule base with more than ``MAX_TERMS`` cliques over the three outputs
is evaluated by clip-and-max on the grid instead (``method="grid"`` forces it).

The rule table. The paper's Table 1 is an image we do not have, so the 21
rules in ``config/fuzzy_rules.yaml`` are ours, from the heuristics of §III.B.
"Growing" means e and ec have the same sign, "shrinking" opposite signs::

    e \\ ec   N (shrinking if e>0)  Z (steady)        P (growing if e>0)
    PB        m,  ss, bb            b,  m,  m         bb, ss, ss
    PM        ms, s,  b             mb, b,  m         b,  s,  s
    PS        s,  s,  mb            m,  bb, m         m,  ms, m
    Z         ms, s,  m             ms, ms, m         ms, s,  m
    (NS, NM, NB mirror PS, PM, PB with N and P swapped)

(each cell kp0, ki0, kd0). Reasons: large |e| and |ec| growing -> kp0 large,
ki0 and kd0 small (bb, ss, ss: push hardest, no integral windup, no
derivative kick); the middle (small error just starting to grow) -> medium,
unchanged; shrinking error -> micro-adjust against overshoot: less kp0 and
ki0, more kd0 to brake, the more so the bigger the error (full kd0 at big
error closing fast); ec = Z with e ≠ 0 (steady-state error) -> kp0 and ki0
large, kd0 unchanged (m), with ki0 largest at small offsets and only m at big
ones (windup); e = Z -> moderate gains (ms, kd0 m), the same for either sign
of ec. kp0 never goes below s (kp0 = 0 would open the position loop).
The table is symmetric under (e, ec) -> (-e, -ec) (the mirrored situation),
not under e -> -e alone: the sign of e·ec tells growing from shrinking.

Use::

    config = FuzzySchedulerConfig.from_params({"fuzzy": {"e_range_m": 2.0}})
    scheduler = FuzzyGainScheduler(load_rule_base(config.rules_path(config_dir)), config)
    kp0, ki0, kd0 = scheduler.infer(e, ec)
    scheduler.rule_activations   # 21 firing strengths, YAML rule order
    rows = BatchFuzzyGainScheduler(rule_base, [config] * 6)
    gains = rows.infer(e6, ec6)        # (6, 3)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from numba import njit

from rfpid_common.config_files import ConfigFileError, read_yaml
from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_section, renamed_section
from rfpid_control.membership import as_trapezoid, trapezoid, trapezoid_grid

INPUTS = ("e", "ec")
OUTPUTS = ("kp0", "ki0", "kd0")
GRID_POINTS = 481  # samples per output universe; centroid error < 1e-4 of the range with the default sets
MAX_TERMS = 256        # inclusion-exclusion terms over the three outputs beyond which the grid method is used
_MIN_BUCKETS = 1024    # Q of the bucket tables (a power of two), raised while a bucket holds > 2 knots
_MAX_BUCKETS = 1 << 14

SPECS = (
    ParamSpec("fuzzy.e_range_m", 2.0, "position error q_e mapped to the edge of the e universe, eq. (18)",
              lo=0.0, lo_open=True),
    ParamSpec("fuzzy.ec_range_mps", 2.0, "error rate q_ec mapped to the edge of the ec universe, eq. (18)",
              lo=0.0, lo_open=True),
    ParamSpec("fuzzy.kp_scale", 1.0, "output factor: kp0 = kp_scale x fuzzy kp0 (1/s)", lo=0.0, lo_open=True),
    ParamSpec("fuzzy.ki_scale", 1.0, "output factor: ki0 = ki_scale x fuzzy ki0 (1/s^2)", lo=0.0),
    ParamSpec("fuzzy.kd_scale", 1.0, "output factor: kd0 = kd_scale x fuzzy kd0", lo=0.0),
    ParamSpec("fuzzy.rules_file", "fuzzy_rules.yaml",
              "rule base YAML (membership functions and 21 rules); a relative path is taken from the config folder"),
)


@dataclass(frozen=True)
class FuzzySchedulerConfig:
    """Scaling factors of eq. (18) and the rule-base file (see ``SPECS``)."""

    e_range_m: float = 2.0
    ec_range_mps: float = 2.0
    kp_scale: float = 1.0
    ki_scale: float = 1.0
    kd_scale: float = 1.0
    rules_file: str = "fuzzy_rules.yaml"

    @classmethod
    def from_params(cls, mapping: Mapping[str, Any] | None = None, section: str = "fuzzy") -> "FuzzySchedulerConfig":
        """Validate the ``<section>.*`` keys of ``mapping`` (other keys belong to other configs)."""
        specs = SPECS if section == "fuzzy" else renamed_section(SPECS, "fuzzy", section)
        return cls(**parse_section(specs, mapping, section))

    def rules_path(self, config_dir: str | Path) -> Path:
        """``rules_file`` resolved against ``config_dir`` (an absolute path is kept)."""
        return Path(config_dir) / self.rules_file


@dataclass(frozen=True)
class FuzzyVariable:
    """A linguistic variable: universe ``[lo, hi]`` and its sets, in order, as trapezoids."""

    name: str
    lo: float
    hi: float
    set_names: tuple[str, ...]
    set_points: tuple[tuple[float, float, float, float], ...]

    def index(self, set_name: str) -> int:
        return self.set_names.index(set_name)


@dataclass(frozen=True)
class Rule:
    """if e is ``e`` and ec is ``ec`` then kp0 is ``kp0``, ki0 is ``ki0``, kd0 is ``kd0``."""

    e: str
    ec: str
    kp0: str
    ki0: str
    kd0: str


@dataclass(frozen=True)
class RuleBase:
    """A validated rule base: the five variables and the rules in file order."""

    path: str
    variables: Mapping[str, FuzzyVariable]
    rules: tuple[Rule, ...]


def load_rule_base(path: str | Path) -> RuleBase:
    """Read and validate a rule-base YAML (format: ``config/fuzzy_rules.yaml``).

    Raises ``ConfigError`` whose one-line message names the file and the key.
    """
    where = str(path)

    def fail(key: str, reason: str):
        raise ConfigError(f"{where}: {key}", reason)

    try:
        doc = read_yaml(Path(path))
    except ConfigFileError as err:
        raise ConfigError(where, str(err).removeprefix(f"{path}: ")) from None
    _check_keys(doc, "", ("universes", "sets", "rules"), fail)

    variables = {}
    for name in INPUTS + OUTPUTS:
        variables[name] = _load_variable(name, doc["universes"], doc["sets"], fail)
    for name in INPUTS:
        _check_coverage(variables[name], fail)

    rules_doc = doc["rules"]
    if not isinstance(rules_doc, list):
        fail("rules", "must be a list of rules")
    rules, seen = [], {}
    for i, item in enumerate(rules_doc):
        key = f"rules[{i}]"
        _check_keys(item, key + ".", INPUTS + OUTPUTS, fail)
        for name in INPUTS + OUTPUTS:
            value, names = item[name], variables[name].set_names
            if not isinstance(value, str) or value not in names:
                fail(f"{key}.{name}", f"unknown set {value!r} (expected one of {', '.join(names)})")
        pair = (item["e"], item["ec"])
        if pair in seen:
            fail(key, f"duplicate rule for e={pair[0]}, ec={pair[1]} (first at rules[{seen[pair]}])")
        seen[pair] = i
        rules.append(Rule(**{name: item[name] for name in INPUTS + OUTPUTS}))
    for e in variables["e"].set_names:
        for ec in variables["ec"].set_names:
            if (e, ec) not in seen:
                fail("rules", f"missing rule for e={e}, ec={ec} (one rule per (e, ec) pair)")
    return RuleBase(where, variables, tuple(rules))


def _check_keys(doc: Any, prefix: str, expected: tuple[str, ...], fail) -> None:
    where = prefix.rstrip(".") or "top level"
    if not isinstance(doc, dict):
        fail(where, f"must be a mapping with keys {', '.join(expected)}")
    for key in doc:
        if key not in expected:
            fail(f"{prefix}{key}", f"unknown key (expected one of {', '.join(expected)})")
    for key in expected:
        if key not in doc:
            fail(f"{prefix}{key}", "missing")


def _number(value: Any, key: str, fail) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        fail(key, f"must be a finite number (got {value!r})")
    return float(value)


def _load_variable(name: str, universes: Any, sets: Any, fail) -> FuzzyVariable:
    for section, doc in (("universes", universes), ("sets", sets)):
        if not isinstance(doc, dict) or name not in doc:
            fail(f"{section}.{name}", "missing")
    uni = universes[name]
    if not isinstance(uni, list) or len(uni) != 2:
        fail(f"universes.{name}", f"must be [lo, hi] (got {uni!r})")
    lo, hi = (_number(v, f"universes.{name}[{i}]", fail) for i, v in enumerate(uni))
    if not lo < hi:
        fail(f"universes.{name}", f"needs lo < hi (got {uni!r})")
    if name in INPUTS and lo != -hi:
        fail(f"universes.{name}", f"an input universe is [-p, p] for eq. (18) (got {uni!r})")
    if name in OUTPUTS and lo < 0.0:
        fail(f"universes.{name}", f"gains are non-negative: lo must be >= 0 (got {uni!r})")
    doc = sets[name]
    if not isinstance(doc, dict) or not doc:
        fail(f"sets.{name}", "must be a non-empty mapping of set name -> points")
    names, points = [], []
    for set_name, pts in doc.items():
        key = f"sets.{name}.{set_name}"
        if not isinstance(pts, list) or len(pts) not in (3, 4):
            fail(key, f"must be [a, b, c] (triangle) or [a, b, c, d] (trapezoid) (got {pts!r})")
        values = [_number(v, f"{key}[{i}]", fail) for i, v in enumerate(pts)]
        if any(x > y for x, y in zip(values, values[1:])):
            fail(key, f"points must be ordered a <= b <= c{' <= d' if len(values) == 4 else ''} (got {pts!r})")
        if values[0] == values[-1]:
            fail(key, f"a set must have non-zero width (got {pts!r})")
        if values[0] < lo or values[-1] > hi:
            fail(key, f"outside the universe [{lo:g}, {hi:g}] (got {pts!r})")
        if name in OUTPUTS and values[-1] - values[0] < 4.0 * (hi - lo) / (GRID_POINTS - 1):
            fail(key, f"narrower than 4 steps of the {GRID_POINTS}-point centroid grid (got {pts!r})")
        names.append(str(set_name))
        points.append(as_trapezoid(values))
    return FuzzyVariable(name, lo, hi, tuple(names), tuple(points))


def _check_coverage(var: FuzzyVariable, fail) -> None:
    """Every point of an input universe must belong to some set (else no rule could fire)."""
    marks = sorted({var.lo, var.hi, *(x for p in var.set_points for x in p if var.lo <= x <= var.hi)})
    probes = marks + [(x + y) / 2.0 for x, y in zip(marks, marks[1:])]
    for x in probes:
        if not any(trapezoid(x, *p) > 0.0 for p in var.set_points):
            fail(f"sets.{var.name}", f"no set covers {var.name} = {x:g} (the sets must cover the universe)")


# --- the inference, compiled (kernel over rows) ------------------------------------------------------
#
# The tables of a rule base are packed into one int64 array ``itab`` and one float64 array ``ftab``
# (few kernel arguments). ``itab`` starts with a header of _H_* fields; ``ftab`` with the input universes
# (lo, hi of e, ec), the output universes (lo, span of kp0, ki0, kd0) and the input sets (a, b, c, d).
_H_NE, _H_NEC, _H_NR, _H_METHOD, _H_NK, _H_PAIRS, _H_CONS, _H_FIRST, _H_TERMS, _H_TCOLS, _H_GRID = range(11)
_HEADER = 11
_F_IN, _F_OUT, _F_SETS = 0, 4, 10
# A term record of ``itab`` (_T_* columns, then its member sets): members, buckets Q, offset of the
# bucket bases (itab), number of bucket-knot tables, their offset (ftab), offset of the pieces' coefficients
# (ftab, 4 per piece: c0 area, c1 area, c0 moment, c1 moment).
_T_N, _T_Q, _T_BASE, _T_NBK, _T_BK, _T_COEF, _T_MEMBERS = range(7)
_FAST, _GRID = 0, 1


@njit(cache=True, inline="always")
def _fuzzify(value, gain, lo, hi, ftab, sets, n, mu, mu_off):
    """Eq. (18): x = value / κ saturated at [lo, hi]; mu[mu_off + k] = μ of input set k (membership.trapezoid)."""
    x = value * gain
    if lo > x:     # min(max(x, lo), hi) as Python's builtins evaluate it
        x = lo
    if hi < x:
        x = hi
    for k in range(n):
        p = sets + 4 * k
        mu[mu_off + k] = trapezoid(x, ftab[p], ftab[p + 1], ftab[p + 2], ftab[p + 3])


@njit(cache=True, inline="always")
def _term_sums(o, strength, k0, itab, ftab):
    """(∫δ du, ∫uδ du) of output o on the grid, from the inclusion-exclusion terms (strength[k0 + k] = A_k).

    The terms are grouped by their first member (in set order): only groups whose first set fired are read.
    """
    nk, tcols, terms = itab[_H_NK], itab[_H_TCOLS], itab[_H_TERMS]
    first = itab[_H_FIRST] + o * (nk + 1)
    area = 0.0
    moment = 0.0
    for k in range(nk):
        a0 = strength[k0 + k]
        if a0 > 0.0:
            for t in range(itab[first + k], itab[first + k + 1]):
                rec = terms + t * tcols
                beta = a0
                for j in range(1, itab[rec + _T_N]):
                    a = strength[k0 + itab[rec + _T_MEMBERS + j]]
                    if a < beta:
                        beta = a
                if beta > 0.0:
                    q = itab[rec + _T_Q]
                    b = int(beta * float(q))
                    piece = itab[itab[rec + _T_BASE] + b]
                    bk = itab[rec + _T_BK] + b
                    nbk = itab[rec + _T_NBK]     # >= 1 tables, usually 2: the first two unrolled
                    piece += beta >= ftab[bk]
                    if nbk > 1:
                        piece += beta >= ftab[bk + q + 1]
                        for j in range(2, nbk):
                            piece += beta >= ftab[bk + j * (q + 1)]
                    c = itab[rec + _T_COEF] + 4 * piece
                    area += ftab[c + 1] * beta + ftab[c]
                    moment += ftab[c + 3] * beta + ftab[c + 2]
    return area, moment


@njit(cache=True, inline="always")
def _grid_sums(o, strength, k0, itab, ftab, agg):
    """(∫δ du, ∫uδ du) of output o by clip-and-max on the grid (strength[k0 + k] = A_k), summed in grid order."""
    nk = itab[_H_NK]
    g_n = agg.shape[0]
    w = itab[_H_GRID]            # ftab: weights w, then w·u, then μ[o, k, :]
    for g in range(g_n):
        agg[g] = 0.0
    for k in range(nk):
        a = strength[k0 + k]
        if a > 0.0:
            mu = w + 2 * g_n + (o * nk + k) * g_n
            for g in range(g_n):
                m = ftab[mu + g]
                v = m if m < a else a
                if v > agg[g]:
                    agg[g] = v
    area = 0.0
    moment = 0.0
    for g in range(g_n):
        area += agg[g] * ftab[w + g]
        moment += agg[g] * ftab[w + g_n + g]
    return area, moment


@njit(cache=True)
def fuzzy_infer_rows(e, ec, rows, itab, ftab, alpha, out):
    """Kernel over rows: Mamdani inference (§III, eq. 17-18) of row i from (e[i], ec[i]).

    ``rows`` (N, 5): 1/κ_e, 1/κ_ec of eq. (18) and the output factors kp_scale, ki_scale, kd_scale;
    ``itab``/``ftab``: the rule base's tables (:class:`BatchFuzzyGainScheduler`); writes the firing
    strengths alpha (N, rules) and the gains out (N, 3). Returns -1, or 2·i (e) / 2·i + 1 (ec) for the
    first row i with a NaN input, before writing anything.
    """
    n = e.shape[0]
    for i in range(n):
        if e[i] != e[i]:
            return 2 * i
        if ec[i] != ec[i]:
            return 2 * i + 1
    ne, nec, nr, nk = itab[_H_NE], itab[_H_NEC], itab[_H_NR], itab[_H_NK]
    mu = np.empty(ne + nec)
    strength = np.empty(3 * nk)
    fired = np.empty(nr, dtype=np.int64)
    agg = np.empty(GRID_POINTS if itab[_H_METHOD] == _GRID else 0)
    pairs, cons = itab[_H_PAIRS], itab[_H_CONS]
    for i in range(n):
        _fuzzify(e[i], rows[i, 0], ftab[_F_IN], ftab[_F_IN + 1], ftab, _F_SETS, ne, mu, 0)
        _fuzzify(ec[i], rows[i, 1], ftab[_F_IN + 2], ftab[_F_IN + 3], ftab, _F_SETS + 4 * ne, nec, mu, ne)
        n_fired = 0
        for r in range(nr):
            a = mu[itab[pairs + 2 * r]]                 # α = min(μ_e, μ_ec)
            b = mu[ne + itab[pairs + 2 * r + 1]]
            if b < a:
                a = b
            alpha[i, r] = a
            if a > 0.0:
                fired[n_fired] = r
                n_fired += 1
        for k in range(3 * nk):
            strength[k] = 0.0
        for j in range(n_fired):                        # A_k = max α over the rules naming set k
            r = fired[j]
            a = alpha[i, r]
            for o in range(3):
                k = o * nk + itab[cons + o * nr + r]
                if a > strength[k]:
                    strength[k] = a
        for o in range(3):
            if itab[_H_METHOD] == _FAST:
                area, moment = _term_sums(o, strength, o * nk, itab, ftab)
            else:
                area, moment = _grid_sums(o, strength, o * nk, itab, ftab, agg)
            centroid = moment / area if area > 0.0 else 0.5   # eq. (17); empty aggregate -> midpoint
            out[i, o] = rows[i, 2 + o] * (ftab[_F_OUT + 2 * o] + ftab[_F_OUT + 2 * o + 1] * centroid)
    return -1


class _Term:
    """One inclusion-exclusion term of one output: sign × (Σ_g w_g·min(β, f_g), Σ_g w_g·u_g·min(β, f_g))
    (area, moment), piecewise linear in β with knots v_1 < ... < v_n, the grid values of f."""

    __slots__ = ("members", "q", "base", "bucket_knots", "coef")

    def __init__(self, members: tuple[int, ...], f: np.ndarray, w: np.ndarray, wu: np.ndarray):
        self.members = members
        sign = 1.0 if len(members) % 2 else -1.0
        pos = f > 0.0
        vals, wa, wm = f[pos], w[pos], wu[pos]
        order = np.argsort(vals, kind="stable")
        vals, wa, wm = vals[order], wa[order], wm[order]
        knots = np.unique(vals)
        n = knots.size
        # Piece i (0..n) holds β in [v_i, v_{i+1}) (v_0 = 0, v_{n+1} = inf): there
        # F = Σ_{f <= v_i} w f + β Σ_{f > v_i} w.
        cut = np.concatenate(([0], np.searchsorted(vals, knots, side="right")))
        low = np.concatenate((np.zeros((1, 2)), np.cumsum(np.stack((wa * vals, wm * vals), axis=1), axis=0)))
        high = np.concatenate((np.cumsum(np.stack((wa, wm), axis=1)[::-1], axis=0)[::-1], np.zeros((1, 2))))
        c0, c1 = sign * low[cut], sign * high[cut]   # (n + 1, 2): area, moment of each piece
        self.coef = np.stack((c0[:, 0], c1[:, 0], c0[:, 1], c1[:, 1]), axis=1)  # (n + 1, 4)
        # Buckets: b = int(β·Q); the knots of bucket b are those with int(v·Q) == b
        # (v·Q is exact, and monotone in v, so the knots of lower buckets are < β).
        q = _MIN_BUCKETS
        while True:
            kb = (knots * q).astype(np.intp)
            per = np.bincount(kb, minlength=q + 1)
            if per.max(initial=0) <= 2 or q >= _MAX_BUCKETS:
                break
            q *= 2
        self.q = q
        self.base = np.searchsorted(kb, np.arange(q + 1), side="left").astype(np.int64)
        self.bucket_knots = []  # the j-th knot of each bucket (inf if it has fewer)
        for j in range(max(1, int(per.max(initial=0)))):
            at = np.minimum(self.base + j, n - 1)
            inside = (self.base + j < n) & (kb[at] == np.arange(q + 1))
            self.bucket_knots.append(np.where(inside, knots[at], np.inf))


class _Tables:
    """What depends on the rule base only (shared by ``take`` copies), packed for ``fuzzy_infer_rows``."""

    def __init__(self, rule_base: RuleBase, method: str):
        v = rule_base.variables
        self.n_rules = len(rule_base.rules)
        outs = [v[name] for name in OUTPUTS]
        self.out = [(var.lo, var.hi - var.lo) for var in outs]
        u = np.linspace(0.0, 1.0, GRID_POINTS)
        w = np.full(GRID_POINTS, 1.0 / (GRID_POINTS - 1))
        w[[0, -1]] *= 0.5  # trapezoid-rule weights
        # Per output: the sets some rule names, and every set's grid membership (u in [0, 1]).
        named = [sorted({var.index(getattr(r, var.name)) for r in rule_base.rules}) for var in outs]
        n_sets = max(len(var.set_names) for var in outs)
        grid_mu = np.zeros((len(outs), n_sets, GRID_POINTS))
        for o, var in enumerate(outs):
            for k, pts in enumerate(var.set_points):
                grid_mu[o, k] = trapezoid_grid(var.lo + (var.hi - var.lo) * u, *pts)
        cliques = [self._cliques(grid_mu[o], named[o]) for o in range(len(outs))]
        n_terms = sum(len(c) for c in cliques)
        if method == "auto":
            method = "fast" if n_terms <= MAX_TERMS else "grid"
        if method not in ("fast", "grid"):
            raise ValueError(f"method must be auto, fast or grid (got {method!r})")
        self.method = method
        self.n_terms = n_terms
        self.terms: list[list[_Term]] = []
        if method == "fast":
            self.terms = [[_Term(members, np.min(grid_mu[o][list(members)], axis=0), w, w * u) for members in c]
                          for o, c in enumerate(cliques)]
        self.itab, self.ftab = self._pack(rule_base, outs, n_sets, grid_mu, w, w * u)

    def _pack(self, rule_base, outs, n_sets, grid_mu, w, wu) -> tuple[np.ndarray, np.ndarray]:
        v = rule_base.variables
        ins = (v["e"], v["ec"])
        ftab: list[float] = [ins[0].lo, ins[0].hi, ins[1].lo, ins[1].hi]
        for lo, span in self.out:
            ftab += [lo, span]
        for var in ins:
            for pts in var.set_points:
                ftab += list(pts)
        rules = rule_base.rules
        itab = [0] * _HEADER
        itab[_H_NE], itab[_H_NEC], itab[_H_NR] = len(ins[0].set_names), len(ins[1].set_names), len(rules)
        itab[_H_METHOD] = _FAST if self.method == "fast" else _GRID
        itab[_H_NK] = n_sets
        itab[_H_PAIRS] = len(itab)
        for r in rules:
            itab += [ins[0].index(r.e), ins[1].index(r.ec)]
        itab[_H_CONS] = len(itab)
        for var in outs:
            itab += [var.index(getattr(r, var.name)) for r in rules]
        itab[_H_GRID] = len(ftab)
        ftab += w.tolist() + wu.tolist() + grid_mu.reshape(-1).tolist()
        depth = max((len(t.members) for ts in self.terms for t in ts), default=1)
        tcols = _T_MEMBERS + depth
        itab[_H_TCOLS] = tcols
        # Terms of output o with first member k: t in [first[o, k], first[o, k + 1]) (DFS order groups them).
        itab[_H_FIRST] = len(itab)
        assert all([t.members[0] for t in ts] == sorted(t.members[0] for t in ts) for ts in self.terms)
        start = 0
        for ts in self.terms or [[]] * len(outs):
            for k in range(n_sets + 1):
                itab.append(start + sum(1 for term in ts if term.members[0] < k))
            start += len(ts)
        itab[_H_TERMS] = len(itab)
        records = len(itab)
        itab += [0] * (start * tcols)
        t = 0
        for ts in self.terms:
            for term in ts:
                rec = records + t * tcols
                itab[rec + _T_N], itab[rec + _T_Q] = len(term.members), term.q
                itab[rec + _T_MEMBERS:rec + _T_MEMBERS + len(term.members)] = term.members
                itab[rec + _T_BASE] = len(itab)
                itab += term.base.tolist()
                itab[rec + _T_NBK], itab[rec + _T_BK] = len(term.bucket_knots), len(ftab)
                for knots in term.bucket_knots:
                    ftab += knots.tolist()
                itab[rec + _T_COEF] = len(ftab)
                ftab += term.coef.reshape(-1).tolist()
                t += 1
        return np.array(itab, dtype=np.int64), np.array(ftab, dtype=np.float64)

    @staticmethod
    def _cliques(mu: np.ndarray, sets: list[int]) -> list[tuple[int, ...]]:
        """Every non-empty set T of ``sets`` whose memberships min_{k∈T} μ_k are > 0 at some grid point."""
        found: list[tuple[int, ...]] = []

        def grow(members: tuple[int, ...], f: np.ndarray, rest: list[int]) -> None:
            for i, k in enumerate(rest):
                g = np.minimum(f, mu[k])
                if g.max() > 0.0:
                    found.append(members + (k,))
                    if len(found) > MAX_TERMS:
                        return
                    grow(members + (k,), g, rest[i + 1:])

        grow((), np.ones(mu.shape[1]), list(sets))
        return found


TABLES_CACHE_SIZE = 8
_tables_by_rule_base: dict[tuple, _Tables] = {}


def _shared_tables(rule_base: RuleBase, method: str) -> _Tables:
    """The ``_Tables`` of a rule base, built once per process (about 35 ms) and shared, read only, by
    every scheduler of that rule base: each flight, node and ``take`` copy builds a scheduler."""
    key = (tuple(rule_base.variables.items()), rule_base.rules, method)
    tables = _tables_by_rule_base.get(key)
    if tables is None:
        if len(_tables_by_rule_base) >= TABLES_CACHE_SIZE:
            _tables_by_rule_base.pop(next(iter(_tables_by_rule_base)))
        tables = _tables_by_rule_base[key] = _Tables(rule_base, method)
    return tables


def _nan_message(code: int) -> str:
    return f"fuzzy scheduler input {'ec' if code % 2 else 'e'} is NaN"


class BatchFuzzyGainScheduler:
    """(kp0, ki0, kd0) of M rows from (e, ec), eq. (17)-(18): one call of the kernel over rows
    ``fuzzy_infer_rows``. A row is one (vehicle, axis) channel; rows share one rule base and may
    differ in the scaling factors of eq. (18) and the output factors (one FuzzySchedulerConfig each).

    ``method``: ``"auto"`` (inclusion-exclusion tables, or the grid method for a rule base
    with more than ``MAX_TERMS`` overlapping output-set combinations), ``"fast"`` or ``"grid"``.
    """

    def __init__(self, rule_base: RuleBase, configs: Sequence[FuzzySchedulerConfig], *, method: str = "auto"):
        self.rule_base = rule_base
        self._tables = _shared_tables(rule_base, method)
        self._set_rows(list(configs))

    def _set_rows(self, configs: list[FuzzySchedulerConfig]) -> None:
        self.configs = configs
        v = self.rule_base.variables
        self._rows = np.array([(v["e"].hi / c.e_range_m, v["ec"].hi / c.ec_range_mps,  # eq. (18): 1/κ = p/q
                                c.kp_scale, c.ki_scale, c.kd_scale) for c in configs], dtype=float).reshape(-1, 5)
        self._alpha = np.zeros((len(configs), self._tables.n_rules))

    @property
    def method(self) -> str:
        """``"fast"`` (inclusion-exclusion tables) or ``"grid"`` (clip-and-max on the grid)."""
        return self._tables.method

    @property
    def size(self) -> int:
        return len(self.configs)

    @property
    def rule_activations(self) -> np.ndarray:
        """(M, rules): firing strength α of each rule at the last ``infer`` (rule-file order); zeros before
        the first call."""
        return self._alpha.copy()

    @property
    def output_max(self) -> np.ndarray:
        """(M, 3): the largest (kp0, ki0, kd0) of each row, each universe's top × its scale."""
        top = np.array([lo + span for lo, span in self._tables.out])
        return self._rows[:, 2:] * top

    def take(self, index) -> "BatchFuzzyGainScheduler":
        """A scheduler of the rows ``index`` (int array, in that order); the tables are shared."""
        index = np.asarray(index, dtype=np.intp).reshape(-1)
        new = object.__new__(BatchFuzzyGainScheduler)
        new.rule_base = self.rule_base
        new._tables = self._tables
        new._set_rows([self.configs[i] for i in index.tolist()])
        return new

    def infer(self, e: np.ndarray, ec: np.ndarray) -> np.ndarray:
        """(M, 3) gains (kp0, ki0, kd0) for errors ``e`` (m) and error rates ``ec`` (m/s), each (M,)."""
        m = self.size
        e = np.ascontiguousarray(e, dtype=float).reshape(-1)
        ec = np.ascontiguousarray(ec, dtype=float).reshape(-1)
        if e.shape != (m,) or ec.shape != (m,):
            raise ValueError(f"e and ec must have shape ({m},) (got {e.shape} and {ec.shape})")
        out = np.empty((m, 3))
        t = self._tables
        code = fuzzy_infer_rows(e, ec, self._rows, t.itab, t.ftab, self._alpha, out)
        if code >= 0:
            raise ValueError(f"{_nan_message(code)} (row {code // 2})")
        return out


class FuzzyGainScheduler:
    """kp0, ki0, kd0 of the position PID from (e, ec), eq. (17)-(18): one row of ``fuzzy_infer_rows``.

    ``infer`` keeps the firing strength of every rule of its last call in
    ``rule_activations`` (rule-file order) for recording and plots.
    """

    def __init__(self, rule_base: RuleBase, config: FuzzySchedulerConfig | None = None):
        self.rule_base = rule_base
        self.config = config or FuzzySchedulerConfig()
        self._batch = BatchFuzzyGainScheduler(rule_base, [self.config])
        self._e, self._ec, self._out = np.zeros(1), np.zeros(1), np.zeros((1, 3))
        t = self._batch._tables
        self._tables = (self._batch._rows, t.itab, t.ftab)
        self._n_rules = t.n_rules
        self._activations = self._batch.rule_activations[0]
        self._activations.flags.writeable = False

    @property
    def rule_activations(self) -> np.ndarray:
        """Firing strength α of each rule at the last ``infer`` call (read-only, rule-file order)."""
        return self._activations

    @property
    def output_max(self) -> tuple[float, float, float]:
        """The largest (kp0, ki0, kd0) the scheduler can give: each output universe's top × its scale."""
        kp, ki, kd = self._batch.output_max[0].tolist()
        return kp, ki, kd

    def infer(self, e: float, ec: float) -> tuple[float, float, float]:
        """(kp0, ki0, kd0) in actual units for error ``e`` (m) and error rate ``ec`` (m/s)."""
        self._e[0], self._ec[0] = e, ec
        alpha = np.empty((1, self._n_rules))   # a new array per call: a recorder may keep the last one
        code = fuzzy_infer_rows(self._e, self._ec, *self._tables, alpha, self._out)
        if code >= 0:
            raise ValueError(_nan_message(code))
        alpha.flags.writeable = False
        self._activations = alpha[0]
        kp0, ki0, kd0 = self._out.tolist()[0]
        return kp0, ki0, kd0
