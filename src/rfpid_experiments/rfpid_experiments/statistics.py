"""Paired comparisons of two controllers over paired seeds (numpy and scipy only, no rclpy).

A seed fixes the air-drag sequence, so controller *a* and controller *b* flown on the same route
with the same seed meet the same disturbance: the comparison is on the per-seed differences
dᵢ = metricᵢ(a) − metricᵢ(b) of a lower-is-better metric (default: 3-D position RMSE), never on
two independent means. For one route and one pair (a, b), :func:`paired_difference` reports

* n, the mean difference d̄ and its 95 % Student-t interval d̄ ± t₀.₉₇₅(n − 1)·s_d/√n
  (:func:`t_interval`), and d̄ relative to the mean of b;
* the two-sided Wilcoxon signed-rank p-value (:func:`wilcoxon_p`, ``scipy.stats.wilcoxon``,
  exact null distribution for small n);
* two effect sizes: Cohen's d_z = d̄ / s_d (:func:`cohen_dz`) and the matched-pairs
  rank-biserial correlation r = (R⁺ − R⁻)/(R⁺ + R⁻) (:func:`rank_biserial`);
* wins: on how many seeds a was strictly lower than b.

Every (route, pair) tested in one report is one family: the Wilcoxon p-values are adjusted by
Holm's step-down procedure (:func:`holm_adjust`) and each cell's verdict is read from its
adjusted p at α = 0.05 (:func:`verdict`). :func:`paired_comparisons` does all of it for a list
of results (dicts as ``rfpid run --json`` prints them, with ``case``, ``controller``, ``seed``
and ``status``). Which pairs are compared is data (:data:`DEFAULT_COMPARISONS`); a pair is tested
on a route only when both controllers flew there, and a seed enters only when both flights
succeeded.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np
from scipy import stats

ALPHA = 0.05
CONFIDENCE = 0.95
# Statuses whose metrics count: "ok" (a finished flight), "unknown" (a recording without a status).
USABLE_STATUSES = ("ok", "unknown")
# Metrics for which lower is better, so "a better than b" means a lower value.
LOWER_IS_BETTER = ("rmse_m", "rmse_after_takeoff_m", "max_error_m", "control_effort_rms_radps", "saturation_time_s")

BETTER, WORSE, NO_DIFFERENCE, NOT_TESTED = ("better than", "worse than", "no significant difference",
                                            "not tested")


class Comparison(NamedTuple):
    """One question a report answers: is controller ``a`` better than controller ``b``?"""

    a: str
    b: str
    question: str


DEFAULT_COMPARISONS: tuple[Comparison, ...] = (
    Comparison("fpid", "pid", "does fuzzy scheduling beat fixed gains?"),
    Comparison("rfpid", "fpid", "does RBF compensation add to fuzzy scheduling?"),
    Comparison("rfpid", "pid", "does the full RFPID beat fixed gains?"),
    Comparison("rfpid", "rfpid_const_jacobian", "does the learned Jacobian matter (vs a constant ξ)?"),
    Comparison("rfpid", "rfpid_no_adaptation", "does the RBF compensation matter (vs the same tuning, frozen at 0)?"),
    Comparison("pid_ff", "pid", "does feed-forward help the fixed-gain cascade?"),
    Comparison("rfpid_ff", "pid_ff", "does RBF/fuzzy help once feed-forward is on?"),
    Comparison("fpid_ff", "pid_ff", "does fuzzy scheduling help once feed-forward is on?"),
)


def with_newcomers(comparisons: Sequence[Comparison], controllers: Sequence[str]) -> tuple[Comparison, ...]:
    """``comparisons`` and, for each of ``controllers`` that none of them names (a controller
    plug-in, a variant of the user's), the question whether it beats each flown controller they
    do name (its baselines), in the order flown; with no such baseline, each newcomer against the
    newcomers flown before it."""
    named = {c for pair in comparisons for c in (pair.a, pair.b)}
    flown = list(dict.fromkeys(controllers))
    new = [c for c in flown if c not in named]
    bases = [c for c in flown if c in named]
    extra = [Comparison(c, base, f"does {c} beat {base}?")
             for i, c in enumerate(new) for base in (bases or new[:i])]
    return tuple(comparisons) + tuple(extra)

# ------------------------------------------------------------------ one sample of differences

def t_interval(values: Sequence[float], confidence: float = CONFIDENCE) -> tuple[float, float]:
    """(mean, half-width) of the Student-t confidence interval of the mean:
    half-width = t_{(1+c)/2}(n − 1) · s / √n, s the sample standard deviation (ddof = 1).
    (NaN, NaN) for no values, (value, NaN) for one."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return math.nan, math.nan
    mean = float(np.mean(x))
    if x.size == 1:
        return mean, math.nan
    sem = float(np.std(x, ddof=1)) / math.sqrt(x.size)
    return mean, float(stats.t.ppf(0.5 + confidence / 2.0, x.size - 1)) * sem


def wilcoxon_p(differences: Sequence[float]) -> float | None:
    """Two-sided p-value of the Wilcoxon signed-rank test that the differences are symmetric
    about 0 (``scipy.stats.wilcoxon``, ``zero_method="wilcox"``: zero differences are dropped).

    scipy's ``method="auto"`` uses the exact null distribution (n ≤ 50, no ties, no zeros), the
    exact sign-flip enumeration when there are ties or zeros and n ≤ 13, the normal approximation
    beyond. None for fewer than 2 differences (no test); 1.0 when every difference is 0 (no
    evidence of any difference; scipy would return NaN)."""
    d = np.asarray(differences, dtype=float)
    if d.size < 2:
        return None
    if not np.any(d):
        return 1.0
    return float(stats.wilcoxon(d, alternative="two-sided", method="auto").pvalue)


def cohen_dz(differences: Sequence[float]) -> float:
    """Cohen's d_z for paired samples: mean of the differences / their standard deviation
    (ddof = 1). 0 when every difference is 0, ±inf when they are all equal and non-zero, NaN
    for fewer than 2."""
    d = np.asarray(differences, dtype=float)
    if d.size < 2:
        return math.nan
    mean, sd = float(np.mean(d)), float(np.std(d, ddof=1))
    if sd == 0.0:
        return 0.0 if mean == 0.0 else math.copysign(math.inf, mean)
    return mean / sd


def rank_biserial(differences: Sequence[float]) -> float:
    """Matched-pairs rank-biserial correlation (Kerby 2014): r = (R⁺ − R⁻) / (R⁺ + R⁻), where R⁺ and
    R⁻ are the sums of the ranks of |d| (average ranks for ties, zeros dropped as in the test) of
    the positive and of the negative differences. −1: a lower on every seed; +1: higher on every
    seed. NaN when no difference is non-zero."""
    d = np.asarray(differences, dtype=float)
    d = d[d != 0.0]
    if d.size == 0:
        return math.nan
    ranks = stats.rankdata(np.abs(d))
    r_plus, r_minus = float(ranks[d > 0].sum()), float(ranks[d < 0].sum())
    return (r_plus - r_minus) / (r_plus + r_minus)


#: Differences whose standard deviation is at most this fraction of their mean (or all zero) are
#: deterministic: the seeds do not move them, so an effect size (d_z, thousands) says nothing.
DETERMINISTIC_SPREAD = 0.01


@dataclass(frozen=True)
class PairedDifference:
    """Statistics of the paired differences a − b (see the module docstring for each)."""

    n: int
    mean: float          # d̄, units of the metric
    half_width: float    # of the 95 % t interval of d̄ (NaN for n = 1)
    spread: float        # standard deviation of the differences (ddof = 1; NaN for n = 1)
    b_mean: float        # mean of b over the same seeds
    wilcoxon_p: float | None  # two-sided; None: no test (n < 2)
    cohen_dz: float
    rank_biserial: float
    wins: int            # seeds with a < b

    @property
    def interval(self) -> tuple[float, float]:
        return self.mean - self.half_width, self.mean + self.half_width

    @property
    def deterministic(self) -> bool:
        """Two or more pairs whose differences the seeds do not move: spread ≤
        :data:`DETERMINISTIC_SPREAD` · |d̄| (every difference 0 included)."""
        return self.n >= 2 and self.spread <= DETERMINISTIC_SPREAD * abs(self.mean)

    @property
    def relative(self) -> float:
        """d̄ / mean of b (NaN if that mean is 0)."""
        return self.mean / self.b_mean if self.b_mean != 0.0 else math.nan

    @property
    def relative_half_width(self) -> float:
        """The interval's half-width / mean of b."""
        return self.half_width / self.b_mean if self.b_mean != 0.0 else math.nan


def paired_difference(a_values: Sequence[float], b_values: Sequence[float]) -> PairedDifference:
    """The paired statistics of ``a_values[i] − b_values[i]`` (same seed at the same index)."""
    a, b = np.asarray(a_values, dtype=float), np.asarray(b_values, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or a.size == 0:
        raise ValueError(f"need two equally long, non-empty samples (got {a.shape} and {b.shape})")
    d = a - b
    mean, half = t_interval(d)
    spread = float(np.std(d, ddof=1)) if d.size > 1 else math.nan
    return PairedDifference(n=int(d.size), mean=mean, half_width=half, spread=spread, b_mean=float(np.mean(b)),
                            wilcoxon_p=wilcoxon_p(d), cohen_dz=cohen_dz(d), rank_biserial=rank_biserial(d),
                            wins=int(np.count_nonzero(d < 0)))


# ------------------------------------------------------------------ the family

def holm_adjust(pvalues: Sequence[float]) -> list[float]:
    """Holm–Bonferroni adjusted p-values, in the order given (Holm 1979).

    Sort the m p-values ascending, p₍₁₎ ≤ … ≤ p₍ₘ₎; the adjusted value of the k-th is
    max_{j ≤ k} min(1, (m − j + 1)·p₍ⱼ₎) — the running maximum keeps the adjusted values in the
    order of the raw ones. Rejecting every hypothesis whose adjusted p is ≤ α is Holm's step-down
    test and controls the family-wise error rate at α. Ties keep their input order, which does
    not change the result."""
    p = [float(v) for v in pvalues]
    if any(not 0.0 <= v <= 1.0 for v in p):
        raise ValueError(f"p-values must lie in [0, 1] (got {p})")
    m = len(p)
    adjusted = [0.0] * m
    running = 0.0
    for rank, i in enumerate(sorted(range(m), key=lambda i: p[i])):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adjusted[i] = running
    return adjusted


def verdict(holm_p: float | None, rank_biserial_r: float, alpha: float = ALPHA) -> str:
    """:data:`BETTER` / :data:`WORSE` (a lower / higher than b) when the Holm-adjusted p ≤ α, the
    direction being the Wilcoxon statistic's own (sign of R⁺ − R⁻, i.e. of the rank-biserial r);
    :data:`NO_DIFFERENCE` when p > α; :data:`NOT_TESTED` when there was no test."""
    if holm_p is None:
        return NOT_TESTED
    if holm_p > alpha or not (rank_biserial_r < 0 or rank_biserial_r > 0):  # r = 0 ⇒ p = 1; guard anyway
        return NO_DIFFERENCE
    return BETTER if rank_biserial_r < 0 else WORSE


def smallest_wilcoxon_p(n: int) -> float:
    """The smallest two-sided exact Wilcoxon signed-rank p-value n pairs can give (no ties, no
    zeros): every difference of one sign, P = 2 · 2⁻ⁿ (n = 5: 0.0625, n = 6: 0.03125)."""
    return min(1.0, 2.0 / 2.0 ** n)


def pairs_needed(family_size: int, alpha: float = ALPHA) -> int:
    """The fewest pairs with which Holm's first step, p₍₁₎ ≤ α/m, can be passed at all:
    the smallest n with 2 · 2⁻ⁿ ≤ α/m (see :func:`smallest_wilcoxon_p`)."""
    n = 1
    while smallest_wilcoxon_p(n) > alpha / max(family_size, 1):
        n += 1
    return n


# ------------------------------------------------------------------ from flight results

def usable(row: dict, metric: str) -> bool:
    """A flight whose ``metric`` counts: usable status and a finite value."""
    value = row.get(metric)
    return (row.get("status", "unknown") in USABLE_STATUSES and isinstance(value, (int, float))
            and math.isfinite(value))


# The kind of a flight whose status is usable but whose metric is missing or not finite.
NOT_COMPUTABLE = "metrics not computable"


def failure_kind(status: str | None) -> str | None:
    """None for a usable status, else the kind of failure: the reason up to its first colon
    (``lost track``, ``left the flight volume``, ``diverged``, ``lost attitude``, ``crashed``,
    ``metrics not computable``, ``graph``, …)."""
    status = "unknown" if status is None else str(status)
    if status in USABLE_STATUSES:
        return None
    return status.split(":", 1)[0].strip() or status


def failure_counts(rows: Iterable[dict], metric: str = "rmse_m") -> Counter:
    """How many of ``rows`` failed, by :func:`failure_kind` (a usable status without a finite
    ``metric`` counts as :data:`NOT_COMPUTABLE`), most frequent first."""
    kinds = Counter()
    for r in rows:
        if not usable(r, metric):
            kinds[failure_kind(r.get("status", "unknown")) or NOT_COMPUTABLE] += 1
    return kinds


def outcome_text(rows: Sequence[dict], metric: str = "rmse_m") -> str:
    """``"28 ok / 2 failed (lost track 1, left the flight volume 1)"``; ``"30 ok"`` without failures.
    ok: the flights whose ``metric`` counts (:func:`usable`)."""
    kinds = failure_counts(rows, metric)
    failed = sum(kinds.values())
    ok = len(rows) - failed
    if not failed:
        return f"{ok} ok"
    detail = ", ".join(f"{kind} {n}" for kind, n in sorted(kinds.items(), key=lambda kv: (-kv[1], kv[0])))
    return f"{ok} ok / {failed} failed ({detail})"


def pairing_unit(row: dict) -> tuple:
    """What pairs two flights: the same ``seed`` (disturbance) and the same ``init_seed``
    (controller initialisation; absent: the seed, as ``rfpid run`` defaults it)."""
    return row.get("seed"), row.get("init_seed", row.get("seed"))


@dataclass(frozen=True)
class PairedSample:
    """The flights of a and b on one route, paired by :func:`pairing_unit`."""

    pairs: tuple            # (seed, init_seed) of each pair used, ascending
    a_values: tuple[float, ...]
    b_values: tuple[float, ...]
    failed_a: int           # flights of a on the route that are not usable
    failed_b: int
    dropped: int            # (seed, init_seed) flown by a or b whose pair is incomplete


def pair_by_seed(results: Iterable[dict], case: str, a: str, b: str, metric: str = "rmse_m") -> PairedSample:
    """Pair the flights of ``a`` and ``b`` on ``case`` by seed (and initialisation seed); failed
    flights are counted, never used."""
    flights: dict[tuple[str, tuple], dict] = {}
    for r in results:
        if r["case"] == case and r["controller"] in (a, b):
            key = (r["controller"], pairing_unit(r))
            if key in flights:
                raise ValueError(f"{case}: two flights of {key[0]} with (seed, init_seed) {key[1]}; pairing needs one")
            flights[key] = r
    good = {key for key, r in flights.items() if usable(r, metric)}
    units = {u for _, u in flights}
    pairs = tuple(sorted((u for u in units if (a, u) in good and (b, u) in good),
                         key=lambda u: [(v is None, v or 0) for v in u]))
    return PairedSample(pairs=pairs,
                        a_values=tuple(float(flights[(a, u)][metric]) for u in pairs),
                        b_values=tuple(float(flights[(b, u)][metric]) for u in pairs),
                        failed_a=sum(c == a and (c, u) not in good for c, u in flights),
                        failed_b=sum(c == b and (c, u) not in good for c, u in flights),
                        dropped=len(units) - len(pairs))


@dataclass(frozen=True)
class PairedCell:
    """One (route, pair) of a report: the sample, its statistics, the Holm-adjusted p, the verdict."""

    case: str
    comparison: Comparison
    metric: str
    sample: PairedSample
    difference: PairedDifference | None  # None: no seed with both flights usable
    holm_p: float | None                 # None: not tested (n < 2)
    family_size: int                     # m of the Holm correction
    verdict: str

    def reachable(self, alpha: float = ALPHA) -> bool:
        """Whether this cell's pairs could give a verdict at all (n ≥ :func:`pairs_needed` of its family)."""
        return self.difference is not None and self.difference.n >= pairs_needed(max(self.family_size, 1), alpha)

    def verdict_text(self, name=str) -> str:
        """The verdict as a phrase, controllers shown by ``name``: "A better than B", "A worse than
        B", "no significant difference", "not tested"."""
        if self.verdict in (BETTER, WORSE):
            return f"{name(self.comparison.a)} {self.verdict} {name(self.comparison.b)}"
        return self.verdict

    def as_dict(self) -> dict:
        """Plain data (for JSON): every field, the comparison as a, b, question; a NaN or an
        infinity (no interval from one pair, d_z of equal differences) is None, JSON has neither."""
        out = asdict(self)
        out["comparison"] = self.comparison._asdict()
        if self.difference is not None:
            out["difference"].update(relative=self.difference.relative, interval=list(self.difference.interval))
        return finite_or_none(out)


def finite_or_none(value):
    """``value`` with every non-finite number replaced by None (lists and dicts walked): JSON has
    no NaN or infinity."""
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def paired_comparisons(results: Sequence[dict], comparisons: Sequence[Comparison] = DEFAULT_COMPARISONS,
                       metric: str = "rmse_m", alpha: float = ALPHA,
                       cases: Sequence[str] | None = None) -> list[PairedCell]:
    """Every (route, pair) whose two controllers both flew the route, route by route
    (``cases``: their order, default as they first appear), pairs in the order of ``comparisons``.

    The Wilcoxon p-values of all cells with a test form one Holm family; each cell's verdict
    is read from its adjusted p at ``alpha``."""
    if metric not in LOWER_IS_BETTER:
        raise ValueError(f"paired verdicts need a lower-is-better metric, one of {LOWER_IS_BETTER} (got {metric!r})")
    cases = list(dict.fromkeys(r["case"] for r in results)) if cases is None else list(cases)
    raw = []
    for case in cases:
        flown = {r["controller"] for r in results if r["case"] == case}
        for comp in comparisons:
            if comp.a in flown and comp.b in flown:
                sample = pair_by_seed(results, case, comp.a, comp.b, metric)
                diff = paired_difference(sample.a_values, sample.b_values) if sample.pairs else None
                raw.append((case, comp, sample, diff))
    tested = [i for i, (*_, diff) in enumerate(raw) if diff is not None and diff.wilcoxon_p is not None]
    adjusted = dict(zip(tested, holm_adjust([raw[i][3].wilcoxon_p for i in tested])))
    return [PairedCell(case=case, comparison=comp, metric=metric, sample=sample, difference=diff,
                       holm_p=adjusted.get(i), family_size=len(tested),
                       verdict=verdict(adjusted.get(i), diff.rank_biserial if diff else math.nan, alpha))
            for i, (case, comp, sample, diff) in enumerate(raw)]


__all__ = ["ALPHA", "BETTER", "DEFAULT_COMPARISONS", "LOWER_IS_BETTER", "NOT_COMPUTABLE", "NOT_TESTED", "NO_DIFFERENCE",
           "USABLE_STATUSES", "WORSE", "Comparison", "PairedCell", "PairedDifference", "PairedSample", "cohen_dz",
           "failure_counts", "failure_kind", "holm_adjust", "outcome_text", "pair_by_seed", "paired_comparisons",
           "paired_difference", "pairing_unit", "pairs_needed",
           "rank_biserial", "smallest_wilcoxon_p", "t_interval", "usable", "verdict", "wilcoxon_p"]
