"""One time base: fakes of the arm, the XELA server and the sound card, each on its own offset and
skewed clock with late, jittery delivery, end up aligned on the host clock within 5 ms."""

import numpy as np
import pytest

from reasoning.errors import ConfigError
from robots.real.clock import (ALIGNMENT_TOLERANCE_S, Stamped, StreamClock, common_window, fit_clock,
                               resample)

HOST_T0_S = 5000.0      # the host's monotonic clock when the recording starts
DURATION_S = 60.0       # a long recording: skew matters most at its end


def _deliver(rng, t_true_s, min_latency_s, mean_jitter_s, hiccups=5):
    """Host arrival times of blocks whose last sample exists at t_true_s: a shared latency, an
    exponential jitter and a few scheduler hiccups of 30-80 ms."""
    late = min_latency_s + rng.exponential(mean_jitter_s, t_true_s.size)
    late[rng.choice(t_true_s.size, hiccups, replace=False)] += rng.uniform(0.03, 0.08, hiccups)
    return t_true_s + late


def _fake_streams(seed):
    rng = np.random.default_rng(seed)
    streams = {}
    # sound card: 44.1 kHz nominal, crystal 70 ppm fast, blocks of 512 frames, ADC latency 0.8 ms
    true_rate = 44100.0 * (1 + 70e-6)
    t_start = HOST_T0_S + 0.013
    end_idx = np.arange(511, int(DURATION_S * 44100), 512)
    streams["audio"] = dict(coord=end_idx, t_true=t_start + end_idx / true_rate, nominal=1 / 44100.0,
                            latency=0.0008, jitter=0.002)
    # XELA server: counter at ~104 Hz (its log shows 102-105 Hz for a nominal 100 Hz), first
    # message number 5548 when we connect, websocket + JSON delivery 1 ms
    rate = 104.3
    counter = np.arange(5548, 5548 + int(DURATION_S * rate))
    streams["tactile"] = dict(coord=counter, t_true=HOST_T0_S + 0.004 + (counter - 5548) / rate,
                              nominal=1 / 100.0, latency=0.001, jitter=0.0015, max_skew_ppm=2e5)
    # UR controller: getTimestamp [s since its boot] at 500 Hz, its clock 40 ppm slow and 12345.6 s
    # ahead; one RTDE packet per period
    ctrl = 12345.6 + np.arange(int(DURATION_S * 500)) * 0.002
    streams["arm"] = dict(coord=ctrl, t_true=HOST_T0_S + (ctrl - 12345.6) * (1 + 40e-6), nominal=1.0,
                          latency=0.0005, jitter=0.0004)
    for s in streams.values():
        s["arrival"] = _deliver(rng, s["t_true"], s["latency"], s["jitter"])
    return streams


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_three_streams_on_skewed_clocks_align_within_5_ms(seed):
    streams = _fake_streams(seed)
    worst = {}
    for name, s in streams.items():
        fit = fit_clock(s["coord"], s["arrival"], s["nominal"], max_skew_ppm=s.get("max_skew_ppm", 2000.0))
        err = fit.host_time(s["coord"]) - s["t_true"]
        worst[name] = float(np.abs(err).max())
    assert max(worst.values()) <= ALIGNMENT_TOLERANCE_S, worst
    # the unaligned alternative fails: arrival stamps are off by up to the hiccups (30-80 ms)
    raw = max(float(np.abs(s["arrival"] - s["t_true"]).max()) for s in streams.values())
    assert raw > 0.03


def test_the_fit_recovers_skew_and_the_known_shared_latency_is_removed():
    s = _fake_streams(3)["audio"]
    fit = fit_clock(s["coord"], s["arrival"], s["nominal"])
    assert fit.skew_ppm == pytest.approx(70.0, abs=2.0)     # the sound card runs 70 ppm fast
    err = fit.host_time(s["coord"]) - s["t_true"]
    assert 0.0 < np.median(err) < 0.0012                    # what is left: the 0.8 ms shared latency
    fit = fit_clock(s["coord"], s["arrival"], s["nominal"], transport_latency_s=0.0008)
    assert np.abs(fit.host_time(s["coord"]) - s["t_true"]).max() < 0.0003
    # a least-squares fit of the same points is biased by the jitter and the hiccups
    b, a = np.polyfit(s["coord"], s["arrival"], 1)
    assert np.abs(a + b * s["coord"] - s["t_true"]).mean() > np.abs(err).mean()


def test_stream_clock_collects_marks_and_a_wrong_nominal_rate_is_refused():
    clk = StreamClock(1 / 100.0)
    for k in range(50):
        clk.mark(k, arrival_s=10.0 + k * 0.01 + (0.003 if k % 7 == 0 else 0.0))
    fit = clk.fit()
    assert fit.host_time(49) == pytest.approx(10.49, abs=1e-9) and len(clk) == 50
    with pytest.raises(ConfigError, match="runs .* ppm against the host's"):
        fit_clock(np.arange(100), 10.0 + np.arange(100) / 48000.0, 1 / 44100.0)


def test_aligned_streams_resample_onto_one_grid():
    t = np.linspace(0.0, 1.0, 101)
    a = Stamped("normal", t, 2.0 * t, "N", 100.0)
    b = Stamped("audio", np.linspace(0.2, 1.2, 1001), np.ones((1001, 2)), "Pa", 1000.0)
    t0, t1 = common_window(a, b)
    assert (t0, t1) == (0.2, 1.0)
    grid = np.linspace(t0, t1, 9)
    assert np.allclose(resample(a, grid), 2.0 * grid)
    assert resample(b, grid).shape == (9, 2)
    with pytest.raises(ConfigError, match="do not overlap"):
        common_window(a, Stamped("late", [5.0, 6.0], [0, 0], "-", 1.0))
