"""Wind at the vehicle (rfpid_sim.wind) and the plant's drag on the air-relative velocity.

Expected values come from MIL-F-8785C (§3.7.2.3, low altitude) written out in this file — length
scales, intensities and the one-sided spectra Φ(ω) — and from the 1-cosine formula of CS-25.341,
never from the functions under test. scipy.signal.welch gives a one-sided PSD per Hz, so the
analytic spectrum it is compared with is S(f) = 2π Φ(2πf) (∫₀^∞ S df = ∫₀^∞ Φ dω = σ²).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import welch

from rfpid_common.parameter_spec import ConfigError
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_sim.quadrotor_plant import QuadrotorPlant
from rfpid_sim.wind import WindConfig, WindField, dryden_psd, dryden_scales

FT = 0.3048
G = 9.81


# ------------------------------------------------------------------ MIL-F-8785C by hand
def mil_scales(altitude_m: float, w20_mps: float):
    """(L_u, L_v, L_w) [m], (σ_u, σ_v, σ_w) [m/s]: h in ft clamped to [10, 1000] ft."""
    h = min(max(altitude_m / FT, 10.0), 1000.0)
    l_w = h
    l_uv = h / (0.177 + 0.000823 * h) ** 1.2
    s_w = 0.1 * w20_mps
    s_uv = s_w / (0.177 + 0.000823 * h) ** 0.4
    return (l_uv * FT, l_uv * FT, l_w * FT), (s_uv, s_uv, s_w)


def mil_phi_u(omega, length, sigma, v):
    return sigma ** 2 * 2.0 * length / (math.pi * v) / (1.0 + (length * omega / v) ** 2)


def mil_phi_vw(omega, length, sigma, v):
    x2 = (length * omega / v) ** 2
    return sigma ** 2 * length / (math.pi * v) * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2


def test_dryden_scales_by_hand_below_the_clamp_and_at_100_ft():
    # 2 m = 6.56 ft < 10 ft: the formulas are taken at h = 10 ft.
    #   0.177 + 0.000823·10 = 0.18523; 0.18523^1.2 = 0.132 21; 0.18523^0.4 = 0.509 43
    #   L_u = L_v = 10 / 0.132 21 = 75.64 ft = 23.055 m, L_w = 10 ft = 3.048 m
    #   σ_w = 0.1 · 15.4 = 1.54 m/s, σ_u = σ_v = 1.54 / 0.509 43 = 3.0230 m/s
    (lu, lv, lw), (su, sv, sw) = dryden_scales(2.0, 15.4)
    assert lu == pytest.approx(23.055, rel=1e-4) and lv == lu
    assert lw == pytest.approx(3.048, rel=1e-12)
    assert sw == pytest.approx(1.54, rel=1e-12)
    assert su == pytest.approx(3.0230, rel=1e-4) and sv == su
    # Anything below 10 ft gives the same numbers (the clamp), the ground included.
    assert dryden_scales(0.0, 15.4) == dryden_scales(2.0, 15.4) == dryden_scales(10.0 * FT, 15.4)
    # 100 ft = 30.48 m: 0.177 + 0.0823 = 0.2593; 0.2593^1.2 = 0.197 95; 0.2593^0.4 = 0.582 80
    #   L_u = 100 / 0.197 95 = 505.17 ft = 153.98 m, L_w = 100 ft = 30.48 m
    #   σ_w = 0.1 · 7.7 = 0.77 m/s, σ_u = 0.77 / 0.582 80 = 1.3212 m/s
    (lu, lv, lw), (su, sv, sw) = dryden_scales(100.0 * FT, 7.7)
    assert lu == pytest.approx(153.98, rel=1e-4) and lv == lu
    assert lw == pytest.approx(30.48, rel=1e-12)
    assert sw == pytest.approx(0.77, rel=1e-12)
    assert su == pytest.approx(1.3212, rel=1e-4) and sv == su
    # The hand numbers above are those of the formula written in this file.
    assert mil_scales(100.0 * FT, 7.7)[0][0] == pytest.approx(153.98, rel=1e-4)


@settings(max_examples=200, deadline=None)
@given(altitude=st.floats(0.0, 2000.0), w20=st.floats(0.0, 50.0))
def test_dryden_scales_follow_the_mil_formulas_at_any_altitude(altitude, w20):
    (lu, lv, lw), (su, sv, sw) = dryden_scales(altitude, w20)
    (elu, elv, elw), (esu, esv, esw) = mil_scales(altitude, w20)
    for got, want in ((lu, elu), (lv, elv), (lw, elw), (su, esu), (sv, esv), (sw, esw)):
        assert got == pytest.approx(want, rel=1e-12, abs=1e-15)
    assert 10.0 * FT - 1e-12 <= lw <= 1000.0 * FT + 1e-12


def test_dryden_psd_is_the_mil_spectrum():
    omega = np.geomspace(1e-3, 1e3, 61)
    length, sigma, v = 28.0, 3.0, 20.0
    assert np.allclose(dryden_psd(0, omega, length, sigma, v), [mil_phi_u(w, length, sigma, v) for w in omega],
                       rtol=1e-12, atol=0.0)
    for comp in (1, 2):
        assert np.allclose(dryden_psd(comp, omega, length, sigma, v), [mil_phi_vw(w, length, sigma, v) for w in omega],
                           rtol=1e-12, atol=0.0)


# ------------------------------------------------------------------ the spectral test
# Altitude 3.75 m = 12.30 ft (above the 10 ft clamp; the centre of the module's 0.5 m bin
# [3.5, 4.0), so the coefficients are those of exactly this altitude). At V = 20 m/s:
# T_u = L_u/V = 28.0/20 = 1.40 s, T_v = 1.40 s, T_w = 3.75/20 = 0.19 s.
ALT_M = 3.75
W20 = 15.4
AIRSPEED = 20.0
DT = 0.001
DURATION_S = 2000.0
PSI = math.radians(75.0)
STEADY = (4.0 * math.cos(PSI), 4.0 * math.sin(PSI), 0.0)   # 4 m/s toward azimuth 75°: not along an
# axis, and placed so that both a frame ignoring the steady direction (u along x) and one with ex,
# ey swapped mix most of v into u (sin²75° = 0.93, cos²150° = 0.75), which the spectra then show
SETTLE_S = 20.0                     # dropped: the filters start stationary at the ground bin


@pytest.fixture(scope="module")
def dryden_series():
    wind = WindField(WindConfig(steady_mps=STEADY, dryden_wind_at_6m_mps=W20, dryden_airspeed_mps=AIRSPEED), DT, seed=7)
    n = round(DURATION_S / DT)
    out = np.empty((n, 3))
    advance = wind.advance
    for i in range(n):
        advance(ALT_M)
        out[i] = wind.turbulence_mps
    out = out[int(SETTLE_S / DT):]
    ex, ey = math.cos(PSI), math.sin(PSI)  # steady horizontal direction
    lx, ly = -ey, ex                     # to its left: +90° about +z
    u = out[:, 0] * ex + out[:, 1] * ey
    v = out[:, 0] * lx + out[:, 1] * ly
    w = out[:, 2]
    return u, v, w


BANDS_HZ = (0.05, 0.158, 0.5, 1.58, 5.0)   # four log-spaced bands over 0.05–5 Hz


def band_ratios(x, phi):
    f, p = welch(x, fs=1.0 / DT, nperseg=2 ** 15)      # 32.8 s segments: 0.031 Hz bins
    s = 2.0 * math.pi * phi(2.0 * math.pi * f)
    ratios = []
    for lo, hi in zip(BANDS_HZ[:-1], BANDS_HZ[1:]):
        band = (f >= lo) & (f < hi)
        assert band.sum() >= 3
        ratios.append(p[band].sum() / s[band].sum())
    return ratios


@pytest.mark.parametrize("component", ["u", "v", "w"])
def test_dryden_spectrum_and_variance_match_mil_f_8785c(dryden_series, component):
    """Band-averaged Welch PSD over the analytic PSD within ±20 % in each of four log-spaced bands
    over 0.05–5 Hz, and the sample variance against σ² of the hand formulas.

    Scatter of a 1980 s record (checked over 40 seeds of an independent AR(1) and of this module:
    1-σ 6 % in the lowest band, whose bandwidth-time product is ~200, and 1–4 % in the others), so
    ±20 % is > 3 σ; a factor-2 one-/two-sided slip, σ_w used for σ_u, L_w for L_u, or a first-order
    shape for v moves some band by > 40 %. Variance: var(σ̂²)/σ⁴ ≈ 2T/T_obs for u (first order:
    3.8 %), 1.25T/T_obs for v and w (3.0 %, 1.1 %); the tolerances are ~3.5 of those."""
    u, v, w = dryden_series
    (lu, lv, lw), (su, sv, sw) = mil_scales(ALT_M, W20)
    assert lu == pytest.approx(28.0, rel=0.01) and lw == pytest.approx(3.75)
    x, sigma, phi, var_tol = {
        "u": (u, su, lambda om: mil_phi_u(om, lu, su, AIRSPEED), 0.13),
        "v": (v, sv, lambda om: mil_phi_vw(om, lv, sv, AIRSPEED), 0.10),
        "w": (w, sw, lambda om: mil_phi_vw(om, lw, sw, AIRSPEED), 0.04),
    }[component]
    ratios = band_ratios(x, phi)
    assert all(abs(r - 1.0) < 0.20 for r in ratios), ratios
    ratio = float(np.var(x)) / sigma ** 2
    assert abs(ratio - 1.0) < var_tol, ratio
    assert abs(float(np.mean(x))) < 0.15 * sigma          # ≈ 4 standard errors (σ√(2T_u/T_obs)) of u's mean


def test_dryden_components_are_uncorrelated(dryden_series):
    """u, v, w are independent filters: a wrong rotation back (v mixed into u) would correlate the
    rotated-back components; |ρ| stays below 0.1 (the 1-σ scatter of ρ is ≈ √(T/T_obs) ≈ 3 %)."""
    u, v, w = dryden_series
    c = np.corrcoef(np.vstack([u, v, w]))
    assert abs(c[0, 1]) < 0.1 and abs(c[0, 2]) < 0.1 and abs(c[1, 2]) < 0.1, c


def test_without_a_horizontal_steady_wind_u_blows_along_x():
    """No horizontal steady wind (only a vertical one): u lies along +x, v along +y. Above the
    corner frequencies Φ_v/Φ_u → 3/2 (Φ_u ≈ 2σ²V/(πLω²), Φ_v ≈ 3σ²V/(πLω²)), so the 1–5 Hz power
    of world x must be u's (±15 %: ~60 bins × 24 segments), not v's 1.5× larger one."""
    wind = WindField(WindConfig(steady_mps=(0.0, 0.0, 2.0), dryden_wind_at_6m_mps=W20, dryden_airspeed_mps=AIRSPEED),
                     DT, seed=3)
    n = 200_000
    out = np.empty((n, 3))
    for i in range(n):
        wind.advance(ALT_M)
        out[i] = wind.turbulence_mps
    (lu, lv, _), (su, sv, _) = mil_scales(ALT_M, W20)
    f, px = welch(out[:, 0], fs=1.0 / DT, nperseg=2 ** 14)
    _, py = welch(out[:, 1], fs=1.0 / DT, nperseg=2 ** 14)
    high = (f > 1.0) & (f < 5.0)
    s_u = (2 * math.pi * mil_phi_u(2 * math.pi * f[high], lu, su, AIRSPEED)).sum()
    s_v = (2 * math.pi * mil_phi_vw(2 * math.pi * f[high], lv, sv, AIRSPEED)).sum()
    assert s_v / s_u > 1.4                                # the two hypotheses are well apart
    assert px[high].sum() / s_u == pytest.approx(1.0, abs=0.15)
    assert py[high].sum() / s_v == pytest.approx(1.0, abs=0.15)


def test_the_turbulence_follows_the_altitude():
    """At 100 ft the scales are those of 100 ft, not of the ground: L_w = 30.5 m instead of the
    clamped 3.05 m, so above w's corners the spectrum is lower (Φ → 3σ²V/(πLω²), σ_w the same).
    1–5 Hz band power of w and u within ±30 % of the 100 ft spectrum (a 100 s record: 7 % 1-σ
    scatter over 8 seeds), where the ground's spectrum for w is 6× off. The first 20 s (> 10 T_w)
    are dropped: the filters start in the ground's stationary state."""
    h = 100.0 * FT                                   # 30.48 m: inside the bin [30.0, 30.5) m, centre 30.25 m
    wind = WindField(WindConfig(steady_mps=(5.0, 0.0, 0.0), dryden_wind_at_6m_mps=W20, dryden_airspeed_mps=AIRSPEED),
                     DT, seed=4)
    n = 120_000
    out = np.empty((n, 3))
    for i in range(n):
        wind.advance(h)
        out[i] = wind.turbulence_mps
    out = out[20_000:]
    f, pw = welch(out[:, 2], fs=1.0 / DT, nperseg=2 ** 14)
    _, pu = welch(out[:, 0], fs=1.0 / DT, nperseg=2 ** 14)
    high = (f > 1.0) & (f < 5.0)
    (lu, _, lw), (su, _, sw) = mil_scales(30.25, W20)           # the bin's centre
    (_, _, lw0), (_, _, sw0) = mil_scales(0.0, W20)
    s_w = (2 * math.pi * mil_phi_vw(2 * math.pi * f[high], lw, sw, AIRSPEED)).sum()
    s_w0 = (2 * math.pi * mil_phi_vw(2 * math.pi * f[high], lw0, sw0, AIRSPEED)).sum()
    s_u = (2 * math.pi * mil_phi_u(2 * math.pi * f[high], lu, su, AIRSPEED)).sum()
    assert s_w0 / s_w > 4.0                          # 6.0: at 1 Hz the ground's w is not yet asymptotic
    assert pw[high].sum() / s_w == pytest.approx(1.0, abs=0.3)
    assert pu[high].sum() / s_u == pytest.approx(1.0, abs=0.3)


# ------------------------------------------------------------------ gusts
def one_cosine(t, a, t0, d):
    return 0.5 * a * (1.0 - math.cos(2.0 * math.pi * (t - t0) / d)) if t0 <= t <= t0 + d else 0.0


def gust_config(steady=(0.0, 0.0, 0.0)):
    return WindConfig(steady_mps=steady, gust_start_s=(2.0, 2.8), gust_length_s=(1.6, 2.0),
                      gust_amplitude_mps=(3.0, 2.0), gust_azimuth_rad=(0.7, -2.0))


def test_one_cosine_gust_shape_and_direction():
    wind = WindField(WindConfig(gust_start_s=(2.0,), gust_length_s=(1.6,), gust_amplitude_mps=(3.0,),
                                gust_azimuth_rad=(0.7,)), DT, seed=0)
    c, s = math.cos(0.7), math.sin(0.7)
    for t in (0.0, 1.0, 1.999999, 3.600001, 4.0, 100.0):
        assert wind.gust_mps(t) == (0.0, 0.0, 0.0), t
    for t, mag in ((2.0, 0.0), (2.4, 1.5), (2.8, 3.0), (3.2, 1.5), (3.6, 0.0)):   # t0, +d/4, +d/2, +3d/4, +d
        gx, gy, gz = wind.gust_mps(t)
        assert gx == pytest.approx(mag * c, abs=1e-12) and gy == pytest.approx(mag * s, abs=1e-12), t
        assert gz == 0.0


def test_overlapping_gusts_add_and_velocity_is_steady_plus_gust():
    steady = (1.0, 2.0, 0.5)
    wind = WindField(gust_config(steady), DT, seed=0)
    assert not wind.turbulent and wind.turbulence_mps == (0.0, 0.0, 0.0)
    for t in np.arange(0.0, 6.0, 0.05):
        g1, g2 = one_cosine(t, 3.0, 2.0, 1.6), one_cosine(t, 2.0, 2.8, 2.0)
        gx = g1 * math.cos(0.7) + g2 * math.cos(-2.0)
        gy = g1 * math.sin(0.7) + g2 * math.sin(-2.0)
        assert wind.gust_mps(t) == pytest.approx((gx, gy, 0.0), abs=1e-12), t
        assert wind.velocity_mps(t) == pytest.approx((1.0 + gx, 2.0 + gy, 0.5), abs=1e-12), t
    # In the overlap (t = 3.2: gust 1 at 3d/4, gust 2 at 0.2 of its length) both are non-zero.
    assert one_cosine(3.2, 3.0, 2.0, 1.6) == pytest.approx(1.5) and one_cosine(3.2, 2.0, 2.8, 2.0) > 0.3


@settings(max_examples=200, deadline=None)
@given(a=st.floats(0.0, 50.0), psi=st.floats(-10.0, 10.0), t0=st.floats(0.0, 1e3), d=st.floats(1e-3, 1e3),
       frac=st.floats(-1.0, 2.0))
def test_any_accepted_gust_stays_within_its_window_and_amplitude(a, psi, t0, d, frac):
    cfg = WindConfig.from_params({"wind": {"gust_start_s": [t0], "gust_length_s": [d], "gust_amplitude_mps": [a],
                                           "gust_azimuth_rad": [psi]}})
    wind = WindField(cfg, DT, seed=0)
    t = t0 + frac * d
    gx, gy, gz = wind.gust_mps(t)
    mag = math.hypot(gx, gy)
    assert math.isfinite(mag) and gz == 0.0
    assert mag <= a * (1.0 + 1e-12)
    if not (t0 <= t <= t0 + d):
        assert mag == 0.0
    elif mag > 1e-9 * max(a, 1.0):
        assert gx * math.cos(psi) + gy * math.sin(psi) == pytest.approx(mag, rel=1e-9)   # along ψ


# ------------------------------------------------------------------ determinism
def turbulence_series(seed, n=3000):
    wind = WindField(WindConfig(steady_mps=(5.0, 0.0, 0.0), dryden_wind_at_6m_mps=15.4), DT, seed=seed)
    out = []
    for i in range(n):
        wind.advance(2.0 + 0.003 * i)        # climbing through several altitude bins
        out.append(wind.turbulence_mps)
    return out


def test_same_seed_same_turbulence_different_seed_different():
    a, b, c = turbulence_series(11), turbulence_series(11), turbulence_series(12)
    assert a == b
    assert all(x != y for x, y in zip(a[:10], c[:10]))


WINDY = WindConfig(steady_mps=(4.0, -2.0, 0.0), dryden_wind_at_6m_mps=15.4, dryden_airspeed_mps=5.0)


def flown_plant(wind, drag_interval_s=1.0, drag_range=(0.07, 0.07), seconds=3.0):
    p = QuadrotorParams.from_params({"drag_coefficient_range": list(drag_range),
                                     "drag_redraw_interval_s": drag_interval_s})
    # 2.5 m: below 10 ft, so the turbulence has the ground's scales from the start.
    plant = QuadrotorPlant(p, 1000.0, seed=5, initial_position_m=(0.0, 0.0, 2.5), wind=wind)
    plant.on_ground = False
    w = p.hover_rotor_speed_radps
    plant.set_state(rotor_speed_radps=[w] * 4)
    turb = []
    for _ in range(int(seconds * 100)):
        plant.advance([w] * 4, 0.01)
        turb.append(plant.wind.turbulence_mps if plant.wind is not None else None)
    return plant, turb


def test_turning_the_wind_on_leaves_the_drag_schedule_unchanged():
    """The drag draws come from the disturbance stream's root, the turbulence from its own
    sub-stream: after flying 3 s (turbulence drawn every step, drag redrawn every second), the
    drag sequence of a windy plant is that of a calm one with the same seed, and that of numpy's
    default_rng(stream_seed(5, DISTURBANCE)) drawn one uniform per second."""
    from rfpid_common.seed_streams import DISTURBANCE, stream_seed
    calm, _ = flown_plant(None, drag_range=(0.07, 0.075))
    windy, _ = flown_plant(WINDY, drag_range=(0.07, 0.075))
    assert windy.wind is not None and windy.wind.turbulent
    times = np.arange(0.0, 30.0, 0.5)
    seq = [windy.drag.coefficient(t) for t in times]
    assert seq == [calm.drag.coefficient(t) for t in times]
    rng = np.random.default_rng(stream_seed(5, DISTURBANCE))
    hand = [float(rng.uniform(0.07, 0.075)) for _ in range(30)]
    assert seq == [hand[int(t)] for t in times]


def test_the_turbulence_is_the_disturbance_streams_sub_stream_1():
    """The plant's turbulence is that of a WindField on stream_seed(seed, DISTURBANCE, 1) — a child
    of the disturbance seed, not the drag's own root (which would correlate the two). The plant
    rests on the ground (rotors stopped), so its field is advanced at the ground's altitude."""
    from rfpid_common.seed_streams import DISTURBANCE, stream_seed
    plant = QuadrotorPlant(QuadrotorParams.from_params({}), 1000.0, seed=5, wind=WINDY)
    hand = WindField(WINDY, DT, stream_seed(5, DISTURBANCE, 1))
    root = WindField(WINDY, DT, stream_seed(5, DISTURBANCE))
    got, expected, from_root = [], [], []
    for _ in range(50):
        plant.advance([0.0] * 4, 0.01)
        got.append(plant.wind.turbulence_mps)
        for _ in range(10):
            hand.advance(0.0)
            root.advance(0.0)
        expected.append(hand.turbulence_mps)
        from_root.append(root.turbulence_mps)
    assert plant.on_ground
    assert got == expected and got != from_root


def test_drag_redraws_do_not_shift_the_turbulence():
    """Redrawing the drag 100× more often (same constant value, more draws from its generator)
    leaves the turbulence series unchanged: the two streams do not share a generator."""
    _, slow = flown_plant(WINDY, drag_interval_s=1.0)
    _, fast = flown_plant(WINDY, drag_interval_s=0.01)
    assert slow == fast
    assert len({t for t in slow}) > 100                       # it is turbulent


# ------------------------------------------------------------------ config refusals
@pytest.mark.parametrize("values, key", [
    ({"gust_start_s": [1.0, 2.0], "gust_length_s": [1.0], "gust_amplitude_mps": [1.0, 1.0],
      "gust_azimuth_rad": [0.0, 0.0]}, "wind.gust_"),
    ({"gust_amplitude_mps": [-1.0]}, "wind.gust_amplitude_mps"),
    ({"dryden_wind_at_6m_mps": 15}, "wind.dryden_wind_at_6m_mps"),
    ({"steady_mps": [5, 0.0, 0.0]}, "wind.steady_mps"),
    ({"steady_mp": [5.0, 0.0, 0.0]}, "wind.steady_mp"),
    ({"gust_length_s": [0.0]}, "wind.gust_length_s"),
    ({"dryden_airspeed_mps": 0.0}, "wind.dryden_airspeed_mps"),
])
def test_wind_config_refusals_name_the_key(values, key):
    with pytest.raises(ConfigError) as err:
        WindConfig.from_params({"wind": values})
    assert err.value.key.startswith(key), err.value.key
    assert "\n" not in str(err.value)


def test_unequal_gust_lists_message_gives_every_length():
    with pytest.raises(ConfigError) as err:
        WindConfig.from_params({"wind": {"gust_start_s": [1.0, 2.0], "gust_length_s": [1.0, 1.0],
                                         "gust_amplitude_mps": [1.0, 1.0], "gust_azimuth_rad": [0.0]}})
    assert "gust_azimuth_rad 1" in str(err.value) and "gust_start_s 2" in str(err.value)


# ------------------------------------------------------------------ the plant: drag on v − v_wind
def held_in_the_air(wind_vec, velocity):
    """A plant far above ground, level, rotors at exactly the hover speed of m = 1.4 kg."""
    k = 0.07
    p = QuadrotorParams.from_params({"drag_coefficient_range": [k, k]})
    plant = QuadrotorPlant(p, 1000.0, seed=2, initial_position_m=(0.0, 0.0, 50.0),
                           wind=WindConfig(steady_mps=wind_vec))
    plant.on_ground = False
    w = math.sqrt(1.4 * G / (4 * 1.105e-5))
    plant.advance([w] * 4)               # one step: the plant takes the wind of the step it is in
    plant.set_state(position_m=[0.0, 0.0, 50.0], velocity_mps=velocity, quaternion_wxyz=[1.0, 0.0, 0.0, 0.0],
                    angular_velocity_radps=[0.0, 0.0, 0.0], rotor_speed_radps=[w] * 4)
    return plant, k, w


def test_steady_wind_pushes_a_vehicle_at_rest_downwind():
    wind_vec = (3.0, -4.0, 1.0)
    plant, k, w = held_in_the_air(wind_vec, [0.0, 0.0, 0.0])
    assert plant.wind_mps == pytest.approx(wind_vec, abs=1e-15)
    speed = math.sqrt(9.0 + 16.0 + 1.0)
    expected = [k * speed * c / 1.4 for c in wind_vec]          # +k‖W‖W/m: drag on 0 − W
    xdot = plant.derivative(plant.x, [w] * 4, k)
    assert xdot[3:6] == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert expected[0] == pytest.approx(0.7641, rel=1e-3)
    # And the integrated motion: after 10 ms the velocity is a·t (drag changes by ~|a|t/‖W‖ ≈ 0.3 %).
    plant.advance([w] * 4, 0.01)
    assert plant.state().velocity_mps == pytest.approx([e * 0.01 for e in expected], rel=5e-3)


def test_a_vehicle_moving_with_the_wind_feels_no_drag():
    wind_vec = (3.0, -4.0, 1.0)
    plant, k, w = held_in_the_air(wind_vec, list(wind_vec))
    xdot = plant.derivative(plant.x, [w] * 4, k)
    assert xdot[3:6] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
    plant.advance([w] * 4, 0.5)
    assert plant.state().velocity_mps == pytest.approx(wind_vec, abs=1e-9)


def test_the_plant_takes_the_gust_of_each_step():
    p = QuadrotorParams.from_params({"drag_coefficient_range": [0.07, 0.07]})
    plant = QuadrotorPlant(p, 1000.0, seed=2, initial_position_m=(0.0, 0.0, 50.0), wind=gust_config())
    plant.on_ground = False
    w = p.hover_rotor_speed_radps
    plant.set_state(rotor_speed_radps=[w] * 4)
    for t_end in (1.0, 2.4, 2.8, 3.2, 5.0):
        plant.advance([w] * 4, t_end - plant.t_s)
        assert plant.t_s == pytest.approx(t_end)
        g1, g2 = one_cosine(t_end, 3.0, 2.0, 1.6), one_cosine(t_end, 2.0, 2.8, 2.0)
        assert plant.wind_mps == pytest.approx((g1 * math.cos(0.7) + g2 * math.cos(-2.0),
                                                g1 * math.sin(0.7) + g2 * math.sin(-2.0), 0.0), abs=1e-9)


def test_the_wind_is_held_over_each_step_at_its_start_value():
    """A step from t = 2.4 s (gust 1 at a quarter of its length: 1.5 m/s, rising at Aπ/d = 5.9 m/s²)
    of a vehicle at rest with hover thrust: Δv/dt = k·1.5²/m along ψ to 1e-4 (the drag changes
    by |a|dt/‖W‖ ≈ 5e-4 % over the step), where the wind of the step's end (1.5059 m/s) would give
    0.8 % more."""
    k = 0.07
    p = QuadrotorParams.from_params({"drag_coefficient_range": [k, k]})
    cfg = WindConfig(gust_start_s=(2.0,), gust_length_s=(1.6,), gust_amplitude_mps=(3.0,), gust_azimuth_rad=(0.7,))
    plant = QuadrotorPlant(p, 1000.0, seed=2, initial_position_m=(0.0, 0.0, 50.0), wind=cfg)
    plant.on_ground = False
    w = math.sqrt(1.4 * G / (4 * 1.105e-5))
    plant.set_state(rotor_speed_radps=[w] * 4)
    plant.advance([w] * 4, 2.4)
    plant.set_state(position_m=[0.0, 0.0, 50.0], velocity_mps=[0.0, 0.0, 0.0], quaternion_wxyz=[1.0, 0.0, 0.0, 0.0],
                    angular_velocity_radps=[0.0, 0.0, 0.0], rotor_speed_radps=[w] * 4)
    assert plant.t_s == pytest.approx(2.4)
    plant.advance([w] * 4)
    a = k * 1.5 ** 2 / 1.4
    v = plant.state().velocity_mps
    assert v[0] / 0.001 == pytest.approx(a * math.cos(0.7), rel=1e-4)
    assert v[1] / 0.001 == pytest.approx(a * math.sin(0.7), rel=1e-4)


# ------------------------------------------------------------------ the kernels against the oracle
# oracles.wind_reference.ReferenceWindField is the pre-kernel scalar WindField. The Dryden step is
# + − × only and the kernels keep its operation order; the gusts' cos is the C library's in both
# (numba compiles math.cos to a call of libm's cos, as CPython's math.cos is): every comparison
# below is bitwise.
def reference_field(cfg, seed, altitude=0.0):
    from oracles.wind_reference import ReferenceWindField
    return ReferenceWindField(cfg, DT, seed, altitude)


ORACLE_WINDS = [
    WindConfig(),
    WindConfig(steady_mps=(3.0, -1.0, 0.2)),
    WindConfig(steady_mps=(5.0, 0.0, 0.0), dryden_wind_at_6m_mps=15.4),
    WindConfig(dryden_wind_at_6m_mps=7.7, dryden_airspeed_mps=3.0),
    WindConfig(gust_start_s=(0.3, 0.5, 0.9, 1.0, 0.6), gust_length_s=(0.6, 0.5, 0.2, 0.4, 0.8),
               gust_amplitude_mps=(4.0, 2.5, 0.0, 3.0, 1.7), gust_azimuth_rad=(0.0, 2.0, 1.0, -2.5, 0.4)),
    WindConfig(steady_mps=(-2.0, 4.0, 0.0), dryden_wind_at_6m_mps=23.2, dryden_airspeed_mps=8.0,
               gust_start_s=(0.2,), gust_length_s=(1.5,), gust_amplitude_mps=(5.0,), gust_azimuth_rad=(0.7,)),
]


def altitude_walk(rng, start, steps):
    """Random walk through the 0.5 m bins, sometimes a jump over several, below ground too."""
    alt = np.array(start, dtype=float)
    out = []
    for _ in range(steps):
        alt = alt + rng.normal(0.0, 0.03, alt.size) + np.where(rng.random(alt.size) < 0.01,
                                                               rng.normal(0.0, 2.0, alt.size), 0.0)
        alt = np.clip(alt, -1.0, 9.0)
        out.append(alt)
    return out


@pytest.mark.parametrize("wind_module", ["compiled", "plain"])
def test_wind_field_is_the_reference_bit_for_bit(wind_module):
    """Every config (calm, steady, turbulent, gusts up to three at once), through altitude bins,
    below ground and across the scalar's noise-block refill (4096 steps): velocity and turbulence
    equal to the last bit. ``plain``: the kernels run as plain Python (NUMBA_DISABLE_JIT)."""
    if wind_module == "plain":
        from plain_python import load_without_jit
        module, steps = load_without_jit("rfpid_sim.wind"), 600
    else:
        from rfpid_sim import wind as module
        steps = 4300
    rng = np.random.default_rng(3)
    start = [0.0, 1.0, 0.2, 3.3, 0.0, -0.4]
    fields = [module.WindField(c, DT, 30 + i, a) for i, (c, a) in enumerate(zip(ORACLE_WINDS, start))]
    oracles = [reference_field(c, 30 + i, a) for i, (c, a) in enumerate(zip(ORACLE_WINDS, start))]
    for f, o in zip(fields, oracles):
        assert f.turbulent == o.turbulent and f.gusts == o.gusts and f.steady == o.steady
        assert f.turbulence_mps == o.turbulence_mps
        if o.turbulent:
            assert f.u_dir == o.u_dir
    for k, alt in enumerate(altitude_walk(rng, start, steps)):
        t = k * DT
        for f, o, a in zip(fields, oracles, alt):
            assert f.velocity_mps(t) == o.velocity_mps(t), (k, o.config)
            assert f.gust_mps(t) == o.gust_mps(t), (k, o.config)
            f.advance(float(a))
            o.advance(float(a))
            assert f.turbulence_mps == o.turbulence_mps, (k, o.config)


def test_batch_wind_rows_are_the_reference_bit_for_bit():
    """N = 6 rows of mixed configs (and a reordered subset kept half way, as the engine drops
    finished flights): row i is the reference field i at every step, bitwise."""
    from rfpid_sim.wind import BatchWindField
    rng = np.random.default_rng(4)
    start = np.array([0.0, 1.0, 0.2, 3.3, 0.0, -0.4])
    seeds = list(range(50, 56))
    batch = BatchWindField(ORACLE_WINDS, DT, seeds, start)
    oracles = [reference_field(c, s, a) for c, s, a in zip(ORACLE_WINDS, seeds, start)]
    rebins = 0
    for k, alt in enumerate(altitude_walk(rng, start, 2000)):
        t = k * DT
        if k == 1100:
            keep = [5, 2, 0, 3]
            batch.take(keep)
            oracles = [oracles[i] for i in keep]
        alt = alt if k < 1100 else alt[[5, 2, 0, 3]]
        assert np.array_equal(batch.velocity_mps(t), [o.velocity_mps(t) for o in oracles]), k
        out = np.full((batch.n, 3), np.nan)
        assert batch.velocity_into(t, out) is out   # what the plant calls each step, into its own array
        assert np.array_equal(out, [o.velocity_mps(t) for o in oracles]), k
        assert np.array_equal(batch.gust_mps(t), [o.gust_mps(t) for o in oracles]), k
        before = batch._bin.copy()
        batch.advance(alt)
        rebins += int(np.count_nonzero(batch._bin != before))
        for o, a in zip(oracles, alt):
            o.advance(float(a))
        assert np.array_equal(batch.turbulence_mps, [o.turbulence_mps for o in oracles]), k
    assert rebins > 50


gust_lists = st.lists(st.tuples(st.floats(0.0, 5.0), st.floats(1e-3, 3.0), st.floats(0.0, 20.0),
                                st.floats(-10.0, 10.0)), min_size=1, max_size=4)


@settings(max_examples=60, deadline=None)
@given(gusts=gust_lists, w6=st.sampled_from([0.0, 7.7, 23.2]), airspeed=st.floats(0.5, 30.0),
       steady=st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-5, 5)), seed=st.integers(0, 2**32 - 1),
       altitudes=st.lists(st.floats(-3.0, 400.0), min_size=1, max_size=12), data=st.data())
def test_any_wind_is_the_reference_bit_for_bit(gusts, w6, airspeed, steady, seed, altitudes, data):
    """Any accepted config, seed and altitude sequence (jumps across many bins, below ground, the
    1000 ft clamp), the gusts at any time, their window edges t_i and t_i + d_i included."""
    from rfpid_sim.wind import BatchWindField
    t0, d, a, psi = (tuple(c) for c in zip(*gusts))
    cfg = WindConfig(steady_mps=steady, dryden_wind_at_6m_mps=w6, dryden_airspeed_mps=airspeed,
                     gust_start_s=t0, gust_length_s=d, gust_amplitude_mps=a, gust_azimuth_rad=psi)
    field, oracle = WindField(cfg, DT, seed, altitudes[0]), reference_field(cfg, seed, altitudes[0])
    batch = BatchWindField([WindConfig(), cfg], DT, [1, seed], [0.0, altitudes[0]])
    edges = [x for t, dd in zip(t0, d) for x in (t, t + dd)]
    times = data.draw(st.lists(st.one_of(st.floats(-1.0, 10.0), st.sampled_from(edges)), min_size=len(altitudes),
                               max_size=len(altitudes)))
    for alt, t in zip(altitudes, times):
        expected = oracle.velocity_mps(t)
        assert field.velocity_mps(t) == expected and field.gust_mps(t) == oracle.gust_mps(t)
        assert tuple(batch.velocity_mps(t)[1]) == expected and tuple(batch.velocity_mps(t)[0]) == (0.0, 0.0, 0.0)
        field.advance(alt)
        oracle.advance(alt)
        batch.advance(np.array([0.0, alt]))
        assert field.turbulence_mps == oracle.turbulence_mps == tuple(batch.turbulence_mps[1])


def test_a_non_finite_altitude_keeps_the_bin_and_leaves_the_other_rows_alone():
    """The reference raises on a NaN altitude (int(nan)); a row keeps its bin (its state is not
    touched by the altitude between bin changes) and the other rows fly on, bitwise the reference."""
    from rfpid_sim.wind import BatchWindField
    cfg = ORACLE_WINDS[2]
    batch = BatchWindField([cfg, cfg], DT, [7, 8], [2.0, 2.0])
    other = reference_field(cfg, 8, 2.0)
    lone = reference_field(cfg, 7, 2.0)
    with pytest.raises(ValueError):
        reference_field(cfg, 7, 2.0).advance(math.nan)
    last = 2.0
    for k in range(300):
        bad = math.nan if 100 <= k < 200 else 2.0 + 0.01 * k
        last = last if math.isnan(bad) else bad
        batch.advance(np.array([bad, 2.0 + 0.01 * k]))
        other.advance(2.0 + 0.01 * k)
        lone.advance(last)                     # the last finite altitude: the bin the row keeps
        assert tuple(batch.turbulence_mps[1]) == other.turbulence_mps
        assert tuple(batch.turbulence_mps[0]) == lone.turbulence_mps, k
    assert batch._bin.tolist() == [9, 9] and np.isfinite(batch.turbulence_mps).all()


def test_compact_generator_gives_the_default_rng_stream():
    from rfpid_sim.wind import compact_generator
    for seed in (0, 5, 2**63 + 11):
        expected = np.random.default_rng(seed).standard_normal(1000)
        assert np.array_equal(compact_generator(seed).standard_normal(1000), expected)
