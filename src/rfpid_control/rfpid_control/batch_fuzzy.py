"""The FPID fuzzy gain scheduler over many rows at once (paper §III, eq. (17)-(18)).

Vectorised :class:`rfpid_control.fuzzy_scheduler.FuzzyGainScheduler`: row r of
:meth:`BatchFuzzyGainScheduler.infer` equals ``FuzzyGainScheduler(rule_base,
configs[r]).infer(e[r], ec[r])``. A row is one (vehicle, axis) channel; rows share
one rule base and may differ in the scaling factors of eq. (18) (``e_range_m``,
``ec_range_mps``) and the output factors (``kp_scale``, ``ki_scale``, ``kd_scale``).

Fuzzification and firing strengths are the scalar's arithmetic (eq. (18): x = e/κ
saturated at ±p; α = min(μ_e, μ_ec)). The centroid of eq. (17), on the scalar's
``GRID_POINTS`` trapezoid-rule grid, is not formed by clipping every fired set at
every grid point. For each output, with A_k = max α over the rules naming set k,
the aggregate is δ(u) = max_k min(A_k, μ_k(u)), and by inclusion-exclusion

    max_k min(A_k, μ_k) = Σ_{T} (−1)^{|T|+1} min(min_{k∈T} A_k, min_{k∈T} μ_k)

over the sets T of output sets whose memberships overlap somewhere on the grid
("cliques": with the repository's rule base the single sets and adjacent pairs;
wider sets give triples too, still exact). Each term is
F_T(β) = Σ_g w_g min(β, f_T(u_g)) (and the same with w_g u_g) for the fixed
function f_T = min_{k∈T} μ_k on the grid: piecewise linear in β with knots at the
grid values of f_T, read from precomputed prefix sums. The piece of β is found
without a search: β·Q (Q a power of two) names a bucket, a table gives the number
of knots below the bucket and the (at most ``K``, usually 2) knots inside it, and
comparing β with those is exact. So a term costs a few gathers per row whatever the
grid size, and the sums equal the scalar's grid sums to rounding (~1e-15 of each
output range; the scalar's own sum is a BLAS dot product).

A rule base with too many overlapping output sets (more than ``MAX_TERMS``
cliques over the three outputs) is evaluated by the chunked brute-force grid
method instead (``method="grid"`` forces it): the scalar's clip-and-max on the
grid, ``CHUNK_ROWS`` rows at a time.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rfpid_control.fuzzy_scheduler import GRID_POINTS, OUTPUTS, FuzzySchedulerConfig, RuleBase
from rfpid_control.membership import trapezoid_grid

MAX_TERMS = 256        # cliques over the three outputs beyond which the grid method is used
CHUNK_ROWS = 256       # rows per block of the grid method
_MIN_BUCKETS = 1024    # Q of the bucket tables (a power of two), raised while a bucket holds > 2 knots
_MAX_BUCKETS = 1 << 14


class _Term:
    """One inclusion-exclusion term of one output: sign × (Σ_g w_g·min(β, f_g), Σ_g w_g·u_g·min(β, f_g))
    (area, moment), piecewise linear in β with knots v_1 < ... < v_n, the grid values of f."""

    __slots__ = ("members", "q", "base", "bucket_knots", "c0a", "c1a", "c0m", "c1m")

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
        self.c0a, self.c0m = c0[:, 0].copy(), c0[:, 1].copy()
        self.c1a, self.c1m = c1[:, 0].copy(), c1[:, 1].copy()
        # Buckets: b = int(β·Q); the knots of bucket b are those with int(v·Q) == b
        # (v·Q is exact, and monotone in v, so the knots of lower buckets are < β).
        q = _MIN_BUCKETS
        while True:
            kb = (knots * q).astype(np.intp)
            per = np.bincount(kb, minlength=q + 1)
            if per.max(initial=0) <= 2 or q >= _MAX_BUCKETS:
                break
            q *= 2
        self.q = float(q)
        self.base = np.searchsorted(kb, np.arange(q + 1), side="left").astype(np.intp)
        self.bucket_knots = []  # the j-th knot of each bucket (inf if it has fewer)
        for j in range(max(1, int(per.max(initial=0)))):
            at = np.minimum(self.base + j, n - 1)
            inside = (self.base + j < n) & (kb[at] == np.arange(q + 1))
            self.bucket_knots.append(np.where(inside, knots[at], np.inf))

    def add_to(self, beta: np.ndarray, area: np.ndarray, moment: np.ndarray) -> None:
        """area += sign·F_area(β), moment += sign·F_moment(β), for β in [0, 1]."""
        b = (beta * self.q).astype(np.intp)
        piece = self.base.take(b)
        for tab in self.bucket_knots:
            piece += beta >= tab.take(b)
        z = self.c1a.take(piece)
        z *= beta
        z += self.c0a.take(piece)
        area += z
        z = self.c1m.take(piece)
        z *= beta
        z += self.c0m.take(piece)
        moment += z


class _Tables:
    """What depends on the rule base only (shared by ``take`` copies)."""

    def __init__(self, rule_base: RuleBase, method: str):
        v = rule_base.variables
        self.inputs = []
        for name in ("e", "ec"):
            var = v[name]
            sets = []
            for a, b, c, d in var.set_points:
                rise = not (a == b and a <= var.lo)   # a left shoulder at the edge never rises
                fall = not (c == d and d >= var.hi)
                sets.append((a, b - a, d, d - c, rise, fall))
            self.inputs.append((var.lo, var.hi, sets))
        self.pairs = [(v["e"].index(r.e), v["ec"].index(r.ec)) for r in rule_base.rules]
        outs = [v[name] for name in OUTPUTS]
        self.out = [(var.lo, var.hi - var.lo) for var in outs]
        u = np.linspace(0.0, 1.0, GRID_POINTS)
        w = np.full(GRID_POINTS, 1.0 / (GRID_POINTS - 1))
        w[[0, -1]] *= 0.5  # the scalar's trapezoid-rule weights
        self.moments = np.stack([w * u, w], axis=1)
        # Per output: the named sets, the rules naming each, their grid memberships.
        self.named: list[list[tuple[int, list[int]]]] = []
        self.grid_mu: list[np.ndarray] = []
        for var in outs:
            by_set: dict[int, list[int]] = {}
            for r, rule in enumerate(rule_base.rules):
                by_set.setdefault(var.index(getattr(rule, var.name)), []).append(r)
            self.named.append(sorted(by_set.items()))
            self.grid_mu.append(np.array([trapezoid_grid(var.lo + (var.hi - var.lo) * u, *pts)
                                          for pts in var.set_points]))
        cliques = [self._cliques(mu, [k for k, _ in named]) for mu, named in zip(self.grid_mu, self.named)]
        n_terms = sum(len(c) for c in cliques)
        if method == "auto":
            method = "fast" if n_terms <= MAX_TERMS else "grid"
        if method not in ("fast", "grid"):
            raise ValueError(f"method must be auto, fast or grid (got {method!r})")
        self.method = method
        self.n_terms = n_terms
        if method == "fast":
            self.terms = [[_Term(members, np.min(mu[list(members)], axis=0), self.moments[:, 1], self.moments[:, 0])
                           for members in c] for mu, c in zip(self.grid_mu, cliques)]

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


class BatchFuzzyGainScheduler:
    """(kp0, ki0, kd0) of M rows from (e, ec), eq. (17)-(18); row r equals
    ``FuzzyGainScheduler(rule_base, configs[r])`` (rfpid_control.fuzzy_scheduler).

    ``method``: ``"auto"`` (inclusion-exclusion tables, or the grid method for a rule base
    with more than ``MAX_TERMS`` overlapping output-set combinations), ``"fast"`` or ``"grid"``.
    """

    def __init__(self, rule_base: RuleBase, configs: Sequence[FuzzySchedulerConfig], *, method: str = "auto"):
        self.rule_base = rule_base
        self._tables = _Tables(rule_base, method)
        self._set_rows(list(configs))

    def _set_rows(self, configs: list[FuzzySchedulerConfig]) -> None:
        self.configs = configs
        v = self.rule_base.variables
        e_range = np.array([c.e_range_m for c in configs], dtype=float)
        ec_range = np.array([c.ec_range_mps for c in configs], dtype=float)
        self._gain = (v["e"].hi / e_range, v["ec"].hi / ec_range)  # eq. (18): 1/κ = p/q
        self._scale = np.array([(c.kp_scale, c.ki_scale, c.kd_scale) for c in configs], dtype=float).reshape(-1, 3)
        self._work = None  # scratch arrays, made at the first infer

    @property
    def method(self) -> str:
        """``"fast"`` (inclusion-exclusion tables) or ``"grid"`` (chunked brute force)."""
        return self._tables.method

    @property
    def size(self) -> int:
        return len(self.configs)

    @property
    def rule_activations(self) -> np.ndarray:
        """(M, rules): firing strength α of each rule at the last ``infer`` (rule-file order), as the
        scalar's ``rule_activations`` of each row; zeros before the first call."""
        if self._work is None:
            return np.zeros((self.size, len(self._tables.pairs)))
        return self._work.alpha.T.copy()

    @property
    def output_max(self) -> np.ndarray:
        """(M, 3): the largest (kp0, ki0, kd0) of each row, each universe's top × its scale."""
        top = np.array([lo + span for lo, span in self._tables.out])
        return self._scale * top

    def take(self, index) -> "BatchFuzzyGainScheduler":
        """A scheduler of the rows ``index`` (int array, in that order); the tables are shared."""
        index = np.asarray(index, dtype=np.intp).reshape(-1)
        new = object.__new__(BatchFuzzyGainScheduler)
        new.rule_base = self.rule_base
        new._tables = self._tables
        new._set_rows([self.configs[i] for i in index.tolist()])
        return new

    # -- inference ---------------------------------------------------------
    def infer(self, e: np.ndarray, ec: np.ndarray) -> np.ndarray:
        """(M, 3) gains (kp0, ki0, kd0) for errors ``e`` (m) and error rates ``ec`` (m/s), each (M,)."""
        m = self.size
        e = np.asarray(e, dtype=float).reshape(-1)
        ec = np.asarray(ec, dtype=float).reshape(-1)
        if e.shape != (m,) or ec.shape != (m,):
            raise ValueError(f"e and ec must have shape ({m},) (got {e.shape} and {ec.shape})")
        bad = np.isnan(e) | np.isnan(ec)
        if bad.any():
            r = int(np.flatnonzero(bad)[0])
            name = "e" if np.isnan(e[r]) else "ec"
            raise ValueError(f"fuzzy scheduler input {name} is NaN (row {r})")
        t = self._tables
        w = self._work
        if w is None:
            w = self._work = _Work(t, m)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for x, gain, spec, mu in zip((e, ec), self._gain, t.inputs, (w.mu_e, w.mu_ec)):
                self._fuzzify(x, gain, spec, mu, w.x)
            for r, (i, j) in enumerate(t.pairs):  # α = min(μ_e, μ_ec)
                np.minimum(w.mu_e[i], w.mu_ec[j], out=w.alpha[r])
            out = np.empty((m, 3))
            for o, (lo, span) in enumerate(t.out):
                strength = self._strengths(o, w)
                acc = w.acc
                if t.method == "fast":
                    self._sums_fast(o, strength, w)
                else:
                    self._sums_grid(o, strength, w)
                centroid = np.full(m, 0.5)  # eq. (17); empty aggregate -> midpoint
                np.divide(acc[1], acc[0], out=centroid, where=acc[0] > 0.0)
                out[:, o] = self._scale[:, o] * (lo + span * centroid)
        return out

    @staticmethod
    def _fuzzify(x: np.ndarray, gain: np.ndarray, spec, mu: np.ndarray, xs: np.ndarray) -> None:
        """Memberships of every set (rows of ``mu``), as membership.trapezoid: for x in [lo, hi],
        max(min(r, f, 1), 0) with r = (x-a)/(b-a), f = (d-x)/(d-c) is the scalar's branch value
        (0/0 of a vertical side is NaN, which fmin ignores)."""
        lo, hi, sets = spec
        np.multiply(x, gain, out=xs)
        np.maximum(xs, lo, out=xs)
        np.minimum(xs, hi, out=xs)
        for y, (a, ba, d, dc, rise, fall) in zip(mu, sets):
            if rise:
                np.subtract(xs, a, out=y)
                y /= ba
                if fall:
                    f = np.subtract(d, xs)
                    f /= dc
                    np.fmin(y, f, out=y)
            elif fall:
                np.subtract(d, xs, out=y)
                y /= dc
            else:
                y.fill(1.0)
            if ba > 0.0 and dc > 0.0:   # no vertical side, no 0/0: clip to [0, 1]
                np.clip(y, 0.0, 1.0, out=y)
            else:
                np.fmin(y, 1.0, out=y)
                np.maximum(y, 0.0, out=y)

    def _strengths(self, o: int, w: "_Work") -> dict[int, np.ndarray]:
        """A_k = max α over the rules naming set k of output o (clip at the max α, eq. 17)."""
        strengths = {}
        for (k, rules), buf in zip(self._tables.named[o], w.strength):
            if len(rules) == 1:
                strengths[k] = w.alpha[rules[0]]
                continue
            np.maximum(w.alpha[rules[0]], w.alpha[rules[1]], out=buf)
            for r in rules[2:]:
                np.maximum(buf, w.alpha[r], out=buf)
            strengths[k] = buf
        return strengths

    def _sums_fast(self, o: int, strength: dict[int, np.ndarray], w: "_Work") -> None:
        area, moment = w.acc
        w.acc.fill(0.0)
        m = area.shape[0]
        for term in self._tables.terms[o]:
            members = term.members
            beta = strength[members[0]]
            if len(members) > 1:
                beta = np.minimum(beta, strength[members[1]], out=w.beta)
                for k in members[2:]:
                    np.minimum(beta, strength[k], out=beta)
            fired = np.greater(beta, 0.0, out=w.fired)
            count = np.count_nonzero(fired)
            if count == 0:
                continue
            if 3 * count > m:
                term.add_to(beta, area, moment)
            else:  # few rows fire this term: work on those only
                rows = np.flatnonzero(fired)
                part_a, part_m = np.zeros(count), np.zeros(count)
                term.add_to(beta[rows], part_a, part_m)
                area[rows] += part_a
                moment[rows] += part_m

    def _sums_grid(self, o: int, strength: dict[int, np.ndarray], w: "_Work") -> None:
        """The scalar's method, CHUNK_ROWS rows at a time: clip each set at A_k, max, grid sums."""
        t = self._tables
        m = w.acc.shape[1]
        for start in range(0, m, CHUNK_ROWS):
            stop = min(start + CHUNK_ROWS, m)
            agg = np.zeros((stop - start, GRID_POINTS))
            for k, a in strength.items():
                part = a[start:stop]
                if part.any():
                    np.maximum(agg, np.minimum(part[:, None], t.grid_mu[o][k][None, :]), out=agg)
            w.acc[:, start:stop] = (agg @ t.moments)[:, ::-1].T  # (area, moment)


class _Work:
    """Scratch arrays of one batch size."""

    def __init__(self, t: _Tables, m: int):
        self.x = np.empty(m)
        self.mu_e = np.empty((len(t.inputs[0][2]), m))
        self.mu_ec = np.empty((len(t.inputs[1][2]), m))
        self.alpha = np.empty((len(t.pairs), m))
        self.strength = np.empty((max(len(n) for n in t.named), m))
        self.beta = np.empty(m)
        self.fired = np.empty(m, dtype=bool)
        self.acc = np.empty((2, m))  # area, moment of one output
