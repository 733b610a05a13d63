"""The RFPID RBF gain compensator over many rows at once (paper §IV, eq. (19)-(27)).

Vectorised :class:`rfpid_control.rbf_compensator.RbfGainCompensator`: row r of
:meth:`BatchRbfGainCompensator.step` equals ``RbfGainCompensator(configs[r],
seed=seeds[r]).step(...)`` fed the same inputs, tick after tick. A row is one
(vehicle, axis) channel. All rows share ``hidden_nodes`` and ``jacobian_source``
(the shapes and the branch structure); every other field of :class:`RbfConfig`
may differ per row (a field equal on all rows is kept as one number, so a uniform
batch carries no per-row copy of its configuration).

Per tick, as the scalar (see its module docstring for the reasons):

1. identifier update on the pair (x(k-1), y_out(k)), eq. (19)-(24): Gaussian
   layer, prediction error of the mean axis velocity, the divergence counter, the
   gradient (w, b, c), the normalised step μ_k = min(μ, s/‖g‖²), the learning error
   clipped to the divergence threshold, momentum, widths ≥ ``min_width`` and centres
   in the input box;
2. the Jacobian ξ of eq. (25) at the current input, bounded (sign prior);
3. eq. (27): k1 accumulates with leak, no integration further into saturation,
   bounds on k1 and on the gains used.

The rare branches are masks over rows: first tick (no prediction), a non-finite
input (e, ∫e, ė, y_out), a non-finite prediction error, parameter vector or
Jacobian, and ``divergence_ticks`` consecutive ticks over ``divergence_error_m``
all reset those rows' identifiers (initial centres regenerated from their seeds,
k1 = 0, gains = the fuzzy k0 clipped) and count the reset.

Arithmetic follows the scalar operation by operation, except three dot products
the scalar leaves to BLAS (y_m = w·h, ‖g‖² and the ξ sum w h/b²·Σc, which
OpenBLAS forms with fused multiply-adds numpy cannot reproduce); those agree to
rounding, so rows agree with the scalar to ~1e-15 relative per tick.

Layout: parameter-major (a row is a column), in blocks of ``CHUNK_ROWS`` rows whose
arrays are contiguous, so that one tick's working arrays stay in cache; scratch
arrays are shared by the blocks. State per row: θ = (w, b, c) and θ(t-1) − θ(t-2)
(2·7m floats), k1, x(k-1), y_out(k-1), the divergence counter, the reset count, the
last effective step, a flag and the seed: 1001 bytes at m = 8
(``state_bytes_per_row``). Initial centres are not stored: a reset regenerates them
from the row's seed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from rfpid_control.rbf_compensator import N_INPUTS, RbfConfig

_VARYING = ("learning_rate", "momentum", "max_effective_step", "error_scale_m",
            "command_scale_mps", "position_scale_m", "input_clip", "centre_spread", "initial_width", "min_width",
            "jacobian_max", "jacobian_min", "constant_jacobian", "k1_leak_per_s", "divergence_error_m")
_SHARED = ("hidden_nodes", "jacobian_source")
CHUNK_ROWS = 1024  # rows per block of a step (keeps the working arrays in cache)


def initial_centres(seed: int, hidden_nodes: int, centre_spread: float) -> np.ndarray:
    """(m, 5) initial centres of RbfGainCompensator(seed=seed): its seeded Latin hypercube."""
    m = hidden_nodes
    rng = np.random.default_rng(seed)
    strata = np.stack([rng.permutation(m) for _ in range(N_INPUTS)], axis=1)
    unit = (strata + rng.uniform(0.0, 1.0, size=(m, N_INPUTS))) / m
    return centre_spread * (2.0 * unit - 1.0)


class _Params:
    """The configuration of the rows: a field equal on every row is one float, else an (M,) array."""

    def __init__(self, configs: Sequence[RbfConfig]):
        self.configs = list(configs)
        for name in _SHARED:
            values = {getattr(c, name) for c in configs}
            if len(values) > 1:
                raise ValueError(f"rbf.{name} must be equal on all rows (got {sorted(values)})")
        first = configs[0]
        self.hidden_nodes = first.hidden_nodes
        self.constant = first.jacobian_source == "constant"
        for name in _VARYING:
            self._set(name, [float(getattr(c, name)) for c in configs])
        for name, fields in (("k1_lo3", "k1_min"), ("k1_hi3", "k1_max"), ("gain_max3", "gain_max"),
                             ("eta3", ("eta_p", "eta_i", "eta_d"))):
            # (3, M), or (3, 1) when equal on all rows: the three gains as one array
            values = np.array([getattr(c, fields) if isinstance(fields, str) else
                               tuple(getattr(c, f) for f in fields) for c in configs], dtype=float).T
            setattr(self, name, values[:, :1].copy() if (values == values[:, :1]).all() else values)
        self._set("divergence_ticks", [int(c.divergence_ticks) for c in configs])
        # The lower bound of ξ: jacobian_min with the sign prior, -jacobian_max without.
        self._set("jacobian_lo", [c.jacobian_min if c.jacobian_sign_prior else -c.jacobian_max for c in configs])

    def _set(self, name: str, values: list) -> None:
        setattr(self, name, values[0] if all(v == values[0] for v in values) else np.array(values))

    @staticmethod
    def _rows_of(v, index):
        if not isinstance(v, np.ndarray):
            return v
        if v.ndim == 2:
            return v if v.shape[1] == 1 else v[:, index]
        return v[index]

    def take(self, index: np.ndarray) -> "_Params":
        new = object.__new__(_Params)
        new.__dict__.update({k: self._rows_of(v, index) for k, v in self.__dict__.items() if k != "configs"})
        new.configs = [self.configs[i] for i in index.tolist()]
        return new

    def cols(self, sl: slice) -> "_Params":
        """The same parameters for the rows ``sl`` (views, no copy)."""
        new = object.__new__(_Params)
        new.__dict__.update({k: self._rows_of(v, sl) for k, v in self.__dict__.items() if k != "configs"})
        return new

    def row(self, name: str, rows: np.ndarray):
        v = getattr(self, name)
        return v[rows] if isinstance(v, np.ndarray) else v


def _numpy_sum(rows: np.ndarray) -> np.ndarray:
    """Σ over axis 0 of (m, n) in the order numpy sums a 1-D array of m (< 8: left to right;
    else eight running sums combined pairwise, then the rest), i.e. the scalar's ``whb.sum()``."""
    m = rows.shape[0]
    if m < 8 or m > 128:
        return rows.sum(axis=0)
    r = rows[:8].copy()
    end = m - m % 8
    for i in range(8, end, 8):
        r += rows[i:i + 8]
    total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    for i in range(end, m):
        total += rows[i]
    return total


def _clip(v, lo, hi, out=None):
    """rbf_compensator._clip elementwise: lo if v < lo, hi if v > hi, else v (NaN stays NaN)."""
    out = np.maximum(v, lo, out=out)
    return np.minimum(out, hi, out=out)


class _Block:
    """The rows ``sl`` of a batch: their parameters, their 2-D state (contiguous, parameter-major:
    θ is (7m, n) with w_j in rows 0..m-1, b_j in m..2m-1, c_ji in 2m + i·m + j; θ(t-1) − θ(t-2);
    k1 (3, n); x(k-1) (5, n)) and scratch arrays."""

    def __init__(self, sl: slice, p: _Params):
        n, m = sl.stop - sl.start, p.hidden_nodes
        self.sl, self.p = sl, p
        self.theta = np.empty((7 * m, n))
        self.dtheta = np.zeros((7 * m, n))
        self.k1 = np.zeros((3, n))
        self.x_prev = np.zeros((N_INPUTS, n))

    def views(self, theta: np.ndarray | None = None):
        """(w, b, c) of θ: (m, n), (m, n), (5, m, n)."""
        theta = self.theta if theta is None else theta
        m = self.p.hidden_nodes
        return theta[:m], theta[m:2 * m], theta[2 * m:].reshape(N_INPUTS, m, -1)


def _blocks(p: _Params, n_rows: int, chunk: int) -> list[_Block]:
    slices = [slice(start, min(start + chunk, n_rows)) for start in range(0, n_rows, chunk)]
    return [_Block(sl, p.cols(sl)) for sl in slices]


class BatchRbfGainCompensator:
    """Online RBF identifier + eq. (27) gain compensation for M rows; row r equals
    ``RbfGainCompensator(configs[r], seed=seeds[r])`` (rfpid_control.rbf_compensator).

    Rows are processed in blocks of ``CHUNK_ROWS`` (each block's arrays contiguous, so a
    tick's working arrays stay in cache).
    """

    _STATE_2D = ("theta", "dtheta", "k1", "x_prev")

    def __init__(self, configs: Sequence[RbfConfig], seeds: Sequence[int | None]):
        configs = list(configs)
        seeds = list(seeds)
        if not configs:
            raise ValueError("a batch needs at least one row")
        if len(seeds) != len(configs):
            raise ValueError(f"one seed per row: {len(configs)} configs, {len(seeds)} seeds")
        self.p = _Params(configs)
        self._seeds = [c.seed if s is None else int(s) for c, s in zip(configs, seeds)]
        n_rows = len(configs)
        self._n = n_rows
        self._chunk = int(CHUNK_ROWS)
        self._blocks = _blocks(self.p, n_rows, self._chunk)
        self._has_prev = np.zeros(n_rows, dtype=bool)
        self._y_prev = np.zeros(n_rows)
        self._over = np.zeros(n_rows, dtype=np.int64)
        self.resets = np.zeros(n_rows, dtype=np.int64)
        self.last_effective_step = np.zeros(n_rows)
        self._restore(np.arange(n_rows))
        self._leak = (None, None)  # (dt, exp(-sigma*dt)) of the last step
        self._works: dict[int, _Work] = {}  # scratch arrays by block size, shared by the blocks

    # -- state ------------------------------------------------------------
    @property
    def size(self) -> int:
        return self._n

    @property
    def configs(self) -> list[RbfConfig]:
        return self.p.configs

    def _full(self, name: str) -> np.ndarray:
        """A 2-D state array of all rows, (·, M)."""
        if not self._blocks:
            return np.zeros((getattr(_Block(slice(0, 0), self.p), name).shape[0], 0))
        return np.concatenate([getattr(b, name) for b in self._blocks], axis=1)

    def _restore(self, rows: np.ndarray) -> None:
        """RbfGainCompensator._restore for ``rows``: initial parameters, k1 = 0, no pair, counter 0."""
        m = self.p.hidden_nodes
        for r in rows.tolist():
            blk = self._blocks[r // self._chunk]
            j = r - blk.sl.start
            blk.theta[:m, j] = 0.0
            blk.theta[m:2 * m, j] = self.p.row("initial_width", r)
            blk.theta[2 * m:, j] = initial_centres(self._seeds[r], m, self.p.row("centre_spread", r)).T.ravel()
            blk.dtheta[:, j] = 0.0
            blk.k1[:, j] = 0.0
            blk.x_prev[:, j] = 0.0
        self._has_prev[rows] = False
        self._y_prev[rows] = 0.0
        self._over[rows] = 0

    def reset(self) -> None:
        """Back to the initial state (new flight) on every row: identifier, k1 = 0, reset count 0."""
        self._restore(np.arange(self.size))
        self.resets[:] = 0
        self.last_effective_step[:] = 0.0

    @property
    def centres(self) -> np.ndarray:
        """(M, m, 5) centres c_j of each row (the scalar's ``centres`` layout)."""
        m = self.p.hidden_nodes
        return self._full("theta")[2 * m:].reshape(N_INPUTS, m, -1).transpose(2, 1, 0).copy()

    @property
    def widths(self) -> np.ndarray:
        """(M, m) widths b_j."""
        m = self.p.hidden_nodes
        return self._full("theta")[m:2 * m].T.copy()

    @property
    def weights(self) -> np.ndarray:
        """(M, m) output weights w_j."""
        return self._full("theta")[:self.p.hidden_nodes].T.copy()

    @property
    def k1(self) -> np.ndarray:
        """(M, 3) compensation (kp1, ki1, kd1) of the last tick."""
        return self._full("k1").T.copy()

    @property
    def state_bytes_per_row(self) -> int:
        """Bytes of per-row state: θ and its last step (2·7m floats), k1 (3), x(k-1) (5), y_out(k-1),
        the divergence counter, the reset count, the last effective step, the pair flag and the seed
        (per-row configuration arrays, kept only for fields that differ between rows, not counted)."""
        m = self.p.hidden_nodes
        per_row = (2 * 7 * m + 3 + N_INPUTS) * 8
        per_row += sum(a.itemsize for a in (self._has_prev, self._y_prev, self._over, self.resets,
                                            self.last_effective_step))
        return per_row + 8  # + the seed

    def take(self, index) -> "BatchRbfGainCompensator":
        """A compensator of the rows ``index`` (int array, in that order), their state carried over."""
        index = np.asarray(index, dtype=np.intp).reshape(-1)
        new = object.__new__(BatchRbfGainCompensator)
        new.p = self.p.take(index)
        new._seeds = [self._seeds[i] for i in index.tolist()]
        new._n = index.size
        new._chunk = self._chunk
        new._blocks = _blocks(new.p, index.size, new._chunk)
        for name in self._STATE_2D:
            full = self._full(name)[:, index]
            for blk in new._blocks:
                setattr(blk, name, np.ascontiguousarray(full[:, blk.sl]))
        for name in ("_has_prev", "_y_prev", "_over", "resets", "last_effective_step"):
            setattr(new, name, getattr(self, name)[index])
        new._leak = (None, None)
        new._works = {}
        return new

    # -- one tick ---------------------------------------------------------
    def _leak_factor(self, dt: float):
        """exp(-σ·dt) per row with math.exp, as the scalar (numpy's exp may differ by an ulp)."""
        if self._leak[0] != dt:
            sigma = self.p.k1_leak_per_s
            if isinstance(sigma, np.ndarray):
                uniq, inv = np.unique(sigma, return_inverse=True)
                leak = np.array([math.exp(-s * dt) for s in uniq.tolist()])[inv]
            else:
                leak = math.exp(-sigma * dt)
            self._leak = (dt, leak)
        return self._leak[1]

    @staticmethod
    def _make_x(p: _Params, gains: np.ndarray, pid_in: np.ndarray, e_n, y_n, out: np.ndarray) -> np.ndarray:
        """(5, n) network input x = (p, i, d, e, y_out) of eq. (26), normalised and clipped:
        x_n = clip(gain_n · (e, ∫e, ė)_n / su) for the three PID terms (``gains``, ``pid_in``: (3, n))."""
        lim = p.input_clip
        pid = out[:3]
        np.multiply(gains, pid_in, out=pid)
        pid /= p.command_scale_mps
        _clip(pid, -lim, lim, out=pid)
        out[3] = e_n
        out[4] = y_n
        return out

    def step(self, e, e_integral, e_rate, y_out, k0, dt_s: float):
        """One tick of every row: position error ``e`` (m), ``∫e`` (m s), ``ė`` (m/s), measured
        position ``y_out`` (m), each (M,), fuzzy gains ``k0`` (M, 3) and the tick period ``dt_s``.

        Returns ``(gains, k1, rbf_jacobian, identification_error, resets)``: (M, 3), (M, 3), (M,),
        (M,), (M,) int, row r equal to the fields of the scalar's RbfStep.
        """
        p = self.p
        n_rows = self.size
        k0 = np.asarray(k0, dtype=float).reshape(n_rows, 3)
        finite_k0 = np.isfinite(k0)
        first = None
        if not finite_k0.all():
            first = int(np.flatnonzero(~finite_k0.all(axis=1))[0])
        dt = float(dt_s)
        if not (dt > 0.0 and math.isfinite(dt)) and (first is None or first > 0):
            raise ValueError(f"dt_s must be finite and positive (got {dt_s!r})")
        if first is not None:
            n = int(np.flatnonzero(~finite_k0[first])[0])
            raise ValueError(f"k0[{n}] must be finite (got {float(k0[first, n])!r}) (row {first})")
        inputs = np.empty((4, n_rows))  # e, ∫e, ė, y_out
        for i, v in enumerate((e, e_integral, e_rate, y_out)):
            inputs[i] = np.asarray(v, dtype=float).reshape(n_rows)
        k0c = np.ascontiguousarray(k0.T)
        finite = np.isfinite(inputs).all(axis=0)
        out = _Out(n_rows, finite)
        leak = self._leak_factor(dt)
        with np.errstate(all="ignore"):
            for blk in self._blocks:
                sl = blk.sl
                self._step_block(blk, inputs[:, sl], k0c[:, sl], dt,
                                 leak[sl] if isinstance(leak, np.ndarray) else leak, out)
            self._has_prev[:] = True

            # Resets: back to the initial state, fuzzy gains (k1 = 0), counted.
            if out.diverged.any():
                rows = np.flatnonzero(out.diverged)
                keep = np.flatnonzero(out.keep_pair)
                x_keep = self._x_fallback(keep, inputs, k0c)
                self._restore(rows)
                self.resets[rows] += 1
                out.gains[rows] = _clip(k0c[:, rows], 0.0, p._rows_of(p.gain_max3, rows)).T
                out.k1[rows] = 0.0
                out.xi[rows] = 0.0
                for j, r in enumerate(keep.tolist()):  # a divergence reset keeps this tick as the next pair
                    blk = self._blocks[r // self._chunk]
                    blk.x_prev[:, r - blk.sl.start] = x_keep[:, j]
                self._y_prev[keep] = inputs[3][keep]
                self._has_prev[keep] = True
        return out.gains, out.k1, out.xi, out.id_err, self.resets.copy()

    def _x_fallback(self, rows: np.ndarray, inputs, k0c) -> np.ndarray:
        """x formed with the fallback gains clip(k0, 0, gain_max), for ``rows``."""
        if rows.size == 0:
            return np.empty((N_INPUTS, 0))
        pr = self.p.take(rows)
        part = inputs[:, rows]
        gains = _clip(k0c[:, rows], 0.0, pr.gain_max3)
        lim = pr.input_clip
        e_n = _clip(part[0] / pr.error_scale_m, -lim, lim)
        y_n = _clip(part[3] / pr.position_scale_m, -lim, lim)
        return self._make_x(pr, gains, part[:3], e_n, y_n, np.empty((N_INPUTS, rows.size)))

    def _step_block(self, blk: _Block, inputs, k0c, dt: float, leak, out: "_Out") -> None:
        """The tick of the rows of ``blk``: steps 1-3 of the scalar."""
        p, sl = blk.p, blk.sl
        n = sl.stop - sl.start
        w = self._works.get(n)
        if w is None:
            w = self._works[n] = _Work(p.hidden_nodes, n)
        e, yv, pid_in = inputs[0], inputs[3], inputs[:3]
        finite = out.finite[sl]
        diverged = out.diverged[sl]
        lim = p.input_clip
        su, se = p.command_scale_mps, p.error_scale_m
        e_n = _clip(e / se, -lim, lim)
        y_n = _clip(yv / p.position_scale_m, -lim, lim)
        gm = p.gain_max3

        # 1. Identifier: learn the pair (x(k-1), y_out(k)), eq. (19)-(24).
        if not p.constant:
            active = finite & self._has_prev[sl]
            if active.any():
                self._identify(blk, w, active, yv, dt, out)
        wt, b, c = blk.views()

        # 2. Jacobian at the current input, with the gains of the last tick (eq. 25):
        #    xi = (1/3) sum_{i<=3} sum_j w_j h_j (c_ji - x_i) / b_j^2, chain rule through su.
        k1 = blk.k1
        g_prev = _clip(k0c + k1, 0.0, gm)
        x = self._make_x(p, g_prev, pid_in, e_n, y_n, w.x)
        xi = out.xi[sl]
        if p.constant:  # the ablation: the identifier bypassed, xi a fixed number
            xi[:] = p.constant_jacobian
        else:
            whb, inv_b2 = self._gaussians(w, x, c, b, w.h)
            whb *= wt
            whb *= inv_b2
            csum = np.add(c[0], c[2], out=w.wh)  # c @ (1, 1, 1, 0, 0), in OpenBLAS's dgemv order
            csum += c[1]
            np.einsum("ij,ij->j", whb, csum, out=xi)
            xi -= _numpy_sum(whb) * ((x[0] + x[1]) + x[2])
            xi /= 3.0 * su
            diverged |= ~np.isfinite(xi)
            _clip(xi, p.jacobian_lo, p.jacobian_max, out=xi)

        # 3. Gain compensation, eq. (27): k1 accumulates, leaks, stays bounded.
        #    The three gains at once, (3, n): dk = (eta · common) · x_n.
        common = dt * (e_n * se) * xi * su
        dk = p.eta3 * common
        dk *= x[:3]
        sat = (dk > 0.0) & (g_prev >= gm)
        sat |= (dk < 0.0) & (g_prev <= 0.0)
        dk[sat] = 0.0  # no integration further into gain saturation
        kn = k1 * leak
        kn += dk
        _clip(kn, p.k1_lo3, p.k1_hi3, out=k1)
        gains = _clip(k0c + k1, 0.0, gm, out=w.gains)
        out.k1[sl] = k1.T
        out.gains[sl] = gains.T
        self._make_x(p, gains, pid_in, e_n, y_n, blk.x_prev)
        self._y_prev[sl] = yv

    @staticmethod
    def _gaussians(w: "_Work", x: np.ndarray, c: np.ndarray, b: np.ndarray, h: np.ndarray):
        """diff = x - c (into w.diff), d2 = ‖x - c_j‖² (w.d2), 1/b² (w.inv_b2), h_j (into h) of eq. (19)."""
        diff, d2, inv_b2 = w.diff, w.d2, w.inv_b2
        np.subtract(x[:, None, :], c, out=diff)
        np.einsum("imn,imn->mn", diff, diff, out=d2)   # (diff * diff).sum over the 5 inputs
        np.multiply(b, b, out=inv_b2)
        np.divide(1.0, inv_b2, out=inv_b2)
        np.multiply(d2, -0.5, out=h)
        h *= inv_b2
        np.exp(h, out=h)
        return h, inv_b2

    def _identify(self, blk: _Block, w: "_Work", active, yv, dt, out: "_Out") -> None:
        """Step 1 on the rows ``active`` of ``blk``: prediction, divergence counting, gradient step."""
        p, sl = blk.p, blk.sl
        m = p.hidden_nodes
        theta, dtheta = blk.theta, blk.dtheta
        wt, b, c = blk.views()
        g = w.g
        h, inv_b2 = self._gaussians(w, blk.x_prev, c, b, g[:m])  # ∂y_m/∂w_j = h_j (22)
        wh = np.multiply(wt, h, out=w.wh)
        err_v = (yv - self._y_prev[sl]) / dt - wh.sum(axis=0)
        err = dt * err_v
        finite_err = np.isfinite(err)
        np.copyto(out.id_err[sl], err, where=active & finite_err)
        diverged = out.diverged[sl]
        diverged |= active & ~finite_err
        counted = active & finite_err
        over = counted & (np.abs(err) > p.divergence_error_m)
        count = self._over[sl]
        count += over
        count[counted & ~over] = 0
        reset_over = over & (count >= p.divergence_ticks)
        diverged |= reset_over
        out.keep_pair[sl] |= reset_over
        learn = counted & ~reset_over

        whb = np.multiply(wh, inv_b2, out=w.whb)
        gb = g[m:2 * m]
        np.multiply(whb, w.d2, out=gb)
        gb *= np.divide(1.0, b, out=w.d2)
        np.multiply(whb[None], w.diff, out=g[2 * m:].reshape(N_INPUTS, m, -1))
        norm2 = np.einsum("ij,ij->j", g, g)
        mu = p.learning_rate
        s = p.max_effective_step
        mu = np.where(mu * norm2 > s, s / norm2, mu)
        np.copyto(self.last_effective_step[sl], mu * norm2, where=learn)
        thr_v = p.divergence_error_m / dt
        step = np.where(learn, mu * _clip(err_v, -thr_v, thr_v), 0.0)
        momentum = np.where(learn, p.momentum, 0.0)
        # theta += (mu_k clip(err)) g + alpha (theta(t-1) - theta(t-2)); rows not learning: + 0.
        new = np.multiply(g, step, out=w.spare)
        new += np.multiply(dtheta, momentum, out=dtheta)
        new += theta
        _, b_new, c_new = blk.views(new)
        np.maximum(b_new, p.min_width, out=b_new)
        lim = p.input_clip
        np.clip(c_new, -lim, lim, out=c_new)
        diverged |= learn & ~np.isfinite(new.sum(axis=0))
        np.subtract(new, theta, out=dtheta)
        blk.theta, w.spare = new, theta  # the new parameters; the old array is the next spare


class _Out:
    """Per-tick outputs and row flags of a step."""

    def __init__(self, n: int, finite: np.ndarray):
        self.finite = finite
        self.diverged = ~finite                      # rows reset this tick
        self.keep_pair = np.zeros(n, dtype=bool)     # reset rows that keep this tick as the next pair
        self.id_err = np.zeros(n)
        self.xi = np.zeros(n)
        self.k1 = np.empty((n, 3))
        self.gains = np.empty((n, 3))


class _Work:
    """Scratch arrays of one block (parameter-major like its state)."""

    def __init__(self, m: int, n: int):
        self.x = np.empty((N_INPUTS, n))
        self.diff = np.empty((N_INPUTS, m, n))
        self.d2 = np.empty((m, n))
        self.inv_b2 = np.empty((m, n))
        self.h = np.empty((m, n))
        self.wh = np.empty((m, n))
        self.whb = np.empty((m, n))
        self.g = np.empty((7 * m, n))
        self.spare = np.empty((7 * m, n))   # swapped with the block's θ at each update
        self.gains = np.empty((3, n))
