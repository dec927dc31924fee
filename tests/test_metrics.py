"""Tests of dhc_bench.eval.metrics: every metric on hand-built trajectories with known answers."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dhc_bench.eval.metrics as M
from dhc_bench.eval.metrics import (
    METRIC_DESCRIPTIONS,
    METRIC_UNITS,
    PRIMARY_METRICS,
    TASK_METRIC_KEYS,
    Trajectory,
    control_total_variation,
    detect_reversals,
    iae,
    limit_cycle_p2p,
    max_error,
    primary_metric,
    ramp_velocity_range,
    ramp_velocity_ripple,
    reversal_peak_error,
    reversal_rms_error,
    rms_error,
    step_mean_error,
    stepper_pulses,
    stuck_fraction,
    task_metrics,
)

DT = 1e-3
T = np.arange(2001) * DT  # 0 .. 2 s, the reset sample plus 2000 steps


def const_error_traj(err: float, x_ref: float = 1e-4, t: np.ndarray = T, **kw) -> Trajectory:
    return Trajectory.from_arrays(t, np.full(len(t), x_ref - err), np.full(len(t), x_ref), **kw)


# ----- Trajectory ------------------------------------------------------------------------------
def _info(k: int, **over) -> dict:
    d = {
        "t": k * DT,
        "x": 1e-6 * k,
        "v": 2e-6 * k,
        "p": 10.0 * k,
        "z": 1e-9 * k,
        "F_f": 0.5 * k,
        "u": 1e-7 * k,
        "x_ref": 1e-4,
        "v_ref": 0.0,
        "F_L": 100.0 if k >= 3 else 0.0,
        "friction": {"Fc": 400.0},
    }
    d.update(over)
    return d


def test_from_infos_copies_every_field_and_ignores_extras():
    infos = [_info(k) for k in range(5)]
    tr = Trajectory.from_infos(infos, dt=DT, steps_per_rev=51200)
    assert len(tr) == 5
    for name in M.ARRAY_FIELDS:
        arr = getattr(tr, name)
        assert arr.dtype == np.float64 and arr.shape == (5,)
        np.testing.assert_array_equal(arr, [info[name] for info in infos])
    np.testing.assert_array_equal(tr.error, 1e-4 - 1e-6 * np.arange(5))
    assert tr.steps_per_rev == 51200 and tr.dt == DT and tr.k4 == 18000.0
    assert tr.terminated is False and tr.termination_reason == ""


def test_from_infos_reads_termination_and_allows_override():
    infos = [_info(k) for k in range(4)]
    infos[-1]["termination_reason"] = "position_limit"
    tr = Trajectory.from_infos(infos)
    assert tr.terminated is True and tr.termination_reason == "position_limit"
    tr2 = Trajectory.from_infos(infos, terminated=False, termination_reason="")
    assert tr2.terminated is False and tr2.termination_reason == ""


def test_trajectory_is_immutable_and_validated():
    tr = Trajectory.from_infos([_info(k) for k in range(3)])
    with pytest.raises(ValueError):
        tr.x[0] = 1.0  # read-only array
    with pytest.raises(AttributeError):
        tr.x = np.zeros(3)  # frozen dataclass
    src = np.zeros(3)
    tr2 = Trajectory.from_arrays([0.0, 1.0, 2.0], src, src)
    src[0] = 5.0
    assert tr2.x[0] == 0.0  # copied
    with pytest.raises(ValueError, match="equal lengths"):
        Trajectory.from_arrays([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], v=[0.0])
    with pytest.raises(ValueError, match="strictly increasing"):
        Trajectory.from_arrays([0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="at least one"):
        Trajectory.from_arrays([], [], [])
    with pytest.raises(ValueError, match="1-D"):
        Trajectory.from_arrays(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="steps_per_rev"):
        Trajectory.from_arrays([0.0], [0.0], [0.0], steps_per_rev=0)
    with pytest.raises(ValueError, match="dt"):
        Trajectory.from_arrays([0.0], [0.0], [0.0], dt=0.0)
    with pytest.raises(TypeError):
        Trajectory.from_arrays([0.0], [0.0], [0.0], velocity=[0.0])
    with pytest.raises(ValueError, match="at least one"):
        Trajectory.from_infos([])
    bad = _info(0)
    del bad["F_f"]
    with pytest.raises(ValueError, match="F_f"):
        Trajectory.from_infos([bad])


def test_from_infos_on_a_real_episode():
    from dhc_env import DHCEnv

    env = DHCEnv(task="step")
    _, info = env.reset(seed=0)
    infos = [info]
    for _ in range(600):
        *_, term, _trunc, info = env.step(np.array([0.0]))
        infos.append(info)
        assert not term
    tr = Trajectory.from_infos(infos)
    assert len(tr) == 601 and tr.t[0] == 0.0 and tr.t[-1] == pytest.approx(0.6, abs=1e-12)
    np.testing.assert_array_equal(tr.x_ref, 1e-4)
    assert tr.F_L[499] == 0.0 and tr.F_L[-1] == 100.0  # the load step at 0.5 s
    # zero action: the piston stays at rest (the error is the full step) until the load pushes it back
    np.testing.assert_allclose(tr.error[:501], 1e-4, rtol=0, atol=1e-12)
    assert np.all(tr.error[501:] > 1e-4) and np.all(tr.error[501:] < 1e-4 + 1e-6)
    m = task_metrics("step", tr)
    assert m["rms_error"] == pytest.approx(rms_error(tr), rel=1e-15)
    assert math.isnan(m["p2p_post_load"]) and m["terminated"] == 0.0 and m["t_end"] == pytest.approx(0.6)


# ----- tracking error --------------------------------------------------------------------------
def test_constant_error_rms_iae_max():
    tr = const_error_traj(3e-6)
    assert rms_error(tr) == pytest.approx(3e-6, rel=1e-12)
    assert rms_error(tr, t_from=0.0) == pytest.approx(3e-6, rel=1e-12)
    assert max_error(tr) == pytest.approx(3e-6, rel=1e-12)
    assert iae(tr) == pytest.approx(3e-6 * 2.0, rel=1e-12)  # |e| * 2 s
    assert iae(tr, t_from=0.5) == pytest.approx(3e-6 * 1.5, rel=1e-12)
    neg = const_error_traj(-3e-6)  # piston beyond the reference: same magnitudes
    assert rms_error(neg) == pytest.approx(3e-6, rel=1e-12)
    assert max_error(neg) == pytest.approx(3e-6, rel=1e-12)
    assert iae(neg) == pytest.approx(6e-6, rel=1e-12)


def test_t_from_excludes_the_start_and_includes_the_edge_sample():
    # cumulative time has round-off: t[200] = 0.20000000000000015, t[-1] = 1.99999999999989
    t = np.concatenate(([0.0], np.cumsum(np.full(2000, DT))))
    e = np.full(2001, 2e-6)
    e[:200] = 1e-3  # huge start transient, t < 0.2
    e[200] = -5e-6  # the sample at t = 0.2 belongs to the window
    tr = Trajectory.from_arrays(t, -e, np.zeros(2001))
    assert max_error(tr) == pytest.approx(5e-6, rel=1e-12)
    expected_rms = math.sqrt((25e-12 + 1800 * 4e-12) / 1801)
    assert rms_error(tr) == pytest.approx(expected_rms, rel=1e-12)
    expected_full = math.sqrt((200 * 1e-6 + 25e-12 + 1800 * 4e-12) / 2001)
    assert rms_error(tr, t_from=0.0) == pytest.approx(expected_full, rel=1e-12)
    assert max_error(tr, t_from=0.0) == pytest.approx(1e-3, rel=1e-12)


def test_iae_is_the_trapezoid_integral():
    t = np.linspace(0.0, 1.0, 1001)
    tr = Trajectory.from_arrays(t, np.zeros_like(t), 4e-6 * t)  # e = 4e-6 t
    assert iae(tr) == pytest.approx(2e-6, rel=1e-12)  # 4e-6 / 2
    tr2 = Trajectory.from_arrays(t, 0.5 * np.ones_like(t), t)  # e = t - 0.5, kink on a node
    assert iae(tr2) == pytest.approx(0.25, rel=1e-12)
    assert iae(tr2, t_from=0.5) == pytest.approx(0.125, rel=1e-12)
    one = Trajectory.from_arrays([0.0], [0.0], [1.0])
    assert iae(one) == 0.0


def test_empty_window_raises():
    tr = const_error_traj(1e-6, t=np.arange(100) * DT)  # ends at 0.099 s
    for fn in (rms_error, max_error, ramp_velocity_ripple, stuck_fraction, ramp_velocity_range):
        with pytest.raises(ValueError, match="no sample"):
            fn(tr)
    with pytest.raises(ValueError, match="no sample"):
        iae(tr, t_from=1.0)
    with pytest.raises(ValueError, match="no sample"):
        step_mean_error(tr, (0.3, 0.5))
    with pytest.raises(ValueError, match="window"):
        limit_cycle_p2p(tr, (0.5, 0.3))


# ----- step task -------------------------------------------------------------------------------
def _step_traj() -> Trajectory:
    # x = x_ref - offset + A sin(2 pi 10 t): A = 1 um, offset 2 um before 1 s; A = 5 um, offset -3 um after
    amp = np.where(T < 1.0, 1e-6, 5e-6)
    off = np.where(T < 1.0, 2e-6, -3e-6)
    x = 1e-4 - off + amp * np.sin(2 * np.pi * 10 * T)
    return Trajectory.from_arrays(T, x, np.full_like(T, 1e-4))


def test_limit_cycle_p2p_of_a_sine():
    tr = _step_traj()
    # extrema of sin(20 pi t) at t = 0.025 + 0.05 k, on the 1 ms grid
    assert limit_cycle_p2p(tr, M.STEP_PRE_LOAD_WINDOW) == pytest.approx(2e-6, rel=1e-9)
    assert limit_cycle_p2p(tr, M.STEP_POST_LOAD_WINDOW) == pytest.approx(1e-5, rel=1e-9)
    assert limit_cycle_p2p(tr) == pytest.approx(1e-5, rel=1e-9)  # default window (1.5, 2.0)
    # a window holding one extremum only: [0.32, 0.325] -> sin rises from sin(0.4pi) to 1
    assert limit_cycle_p2p(tr, (0.32, 0.325)) == pytest.approx(1e-6 * (1 - math.sin(0.4 * math.pi)), rel=1e-6)


def test_step_mean_error_is_the_signed_offset():
    tr = _step_traj()
    # both windows hold whole periods plus one end sample at a zero of the sine
    assert step_mean_error(tr, M.STEP_PRE_LOAD_WINDOW) == pytest.approx(2e-6, abs=1e-17)
    assert step_mean_error(tr, M.STEP_POST_LOAD_WINDOW) == pytest.approx(-3e-6, abs=1e-17)
    assert step_mean_error(tr) == pytest.approx(-3e-6, abs=1e-17)


def test_step_task_metrics_match_the_functions():
    tr = _step_traj()
    m = task_metrics("step", tr)
    assert list(m) == list(TASK_METRIC_KEYS["step"])
    assert m["p2p_pre_load"] == pytest.approx(2e-6, rel=1e-9)
    assert m["p2p_post_load"] == pytest.approx(1e-5, rel=1e-9)
    assert m["mean_error_pre_load"] == pytest.approx(2e-6, abs=1e-17)
    assert m["mean_error_post_load"] == pytest.approx(-3e-6, abs=1e-17)
    assert m["iae"] == iae(tr, 0.0)
    assert m["rms_error"] == rms_error(tr, 0.2)
    assert m["rms_error_full"] == rms_error(tr, 0.0)
    assert m["max_error"] == max_error(tr, 0.2)
    assert m["control_tv"] == 0.0 and math.isnan(m["stepper_pulses"])
    assert m["terminated"] == 0.0 and m["t_end"] == 2.0
    assert m[primary_metric("step")] == m["p2p_post_load"]


def test_scale_v1_step_metrics_on_the_sine():
    tr = _step_traj()
    # over [0.5, 0.7] s: e = 2 um - 1 um sin(20 pi t) > 0, two whole periods (the sine integrates to 0)
    assert M.iae(tr, *M.STEP_LOAD_RECOVERY_WINDOW) == pytest.approx(0.2 * 2e-6, rel=1e-9)
    assert M.max_error(tr, *M.STEP_LOAD_RECOVERY_WINDOW) == pytest.approx(3e-6, rel=1e-12)  # sin = -1 at 0.575 s
    assert M.settled_abs_mean_error(tr) == pytest.approx(3e-6, rel=1e-9)  # max(|2|, |-3|) um
    assert M.settled_abs_mean_error(tr, (M.STEP_PRE_LOAD_WINDOW,)) == pytest.approx(2e-6, rel=1e-9)
    with pytest.raises(ValueError, match="at least one window"):
        M.settled_abs_mean_error(tr, ())
    m = task_metrics("step", tr)
    assert m["load_recovery_iae"] == M.iae(tr, 0.5, 0.7)
    assert m["load_recovery_max_error"] == M.max_error(tr, 0.5, 0.7)
    assert m["abs_mean_error_settled"] == M.settled_abs_mean_error(tr)


def test_iae_settled_and_windowed_iae():
    tr = const_error_traj(-1e-6)
    assert M.METRICS["iae_settled"].compute(tr) == pytest.approx(1.8e-6, rel=1e-9)  # 1 um over [0.2, 2] s
    assert iae(tr, 0.5, 0.7) == pytest.approx(0.2e-6, rel=1e-9)
    assert max_error(tr, 0.0, 0.1) == pytest.approx(1e-6)
    for task in ("step", "ramp", "triangle", "tracking"):
        assert "iae_settled" in TASK_METRIC_KEYS[task] and "control_tv" in TASK_METRIC_KEYS[task]
    with pytest.raises(ValueError):
        iae(tr, 2.5, 3.0)


# ----- ramp task -------------------------------------------------------------------------------
T_RAMP = np.arange(2000) * DT  # 0 .. 1.999 s: 1800 samples from 0.2 s on


def test_ramp_velocity_range_and_ripple():
    v = np.full(2000, 1.0)  # absurd before 0.2 s, must be excluded
    k = np.arange(1800)
    v[200:] = 5e-5 + 2e-5 * (-1.0) ** k  # 7e-5, 3e-5, 7e-5, ...
    tr = Trajectory.from_arrays(T_RAMP, 5e-5 * T_RAMP, 5e-5 * T_RAMP, v=v, v_ref=np.full(2000, 5e-5))
    vmin, vmax = ramp_velocity_range(tr)
    assert vmin == pytest.approx(3e-5, rel=1e-12) and vmax == pytest.approx(7e-5, rel=1e-12)
    assert ramp_velocity_ripple(tr) == pytest.approx(2e-5, rel=1e-9)
    assert ramp_velocity_range(tr, t_from=0.0) == (pytest.approx(3e-5, rel=1e-12), 1.0)
    m = task_metrics("ramp", tr)
    assert list(m) == list(TASK_METRIC_KEYS["ramp"])
    assert m["v_min"] == vmin and m["v_max"] == vmax and m["v_ripple"] == ramp_velocity_ripple(tr)
    assert m["stuck_fraction"] == 0.0  # never below 5e-6
    assert m["max_error"] == 0.0 and m[primary_metric("ramp")] == m["max_error"]


def test_stuck_fraction():
    v_ref = np.full(2000, 5e-5)
    v = np.zeros(2000)  # stuck before 0.2 s: excluded
    seg = np.concatenate(
        [
            np.zeros(300),  # stuck
            np.full(150, 4.9e-6),  # stuck: below 10 % of 5e-5
            np.full(150, -4.9e-6),  # stuck
            np.full(200, 5.1e-6),  # not stuck (above 10 %), stuck at a 20 % threshold
            np.full(100, -5e-5),  # moving backwards at full speed: not stuck
            np.full(900, 5e-5),  # tracking
        ]
    )
    v[200:] = seg
    v_ref[1900:] = 0.0  # reference at rest: excluded (these 100 samples have v = 5e-5)
    tr = Trajectory.from_arrays(T_RAMP, np.zeros(2000), np.zeros(2000), v=v, v_ref=v_ref)
    assert stuck_fraction(tr) == pytest.approx(600 / 1700, rel=1e-12)
    assert stuck_fraction(tr, threshold=0.2) == pytest.approx(800 / 1700, rel=1e-12)
    assert stuck_fraction(tr, t_from=0.0) == pytest.approx(800 / 1900, rel=1e-12)
    with pytest.raises(ValueError, match="threshold"):
        stuck_fraction(tr, threshold=0.0)
    still = Trajectory.from_arrays(T_RAMP, np.zeros(2000), np.zeros(2000))
    with pytest.raises(ValueError, match="does not move"):
        stuck_fraction(still)
    assert math.isnan(task_metrics("ramp", still)["stuck_fraction"])


# ----- reversals (triangle task) ---------------------------------------------------------------
def _triangle_table() -> np.ndarray:
    from dhc_env.references import TriangleReference

    return TriangleReference().table(T)


def test_detect_reversals_on_the_env_triangle():
    tab = _triangle_table()
    np.testing.assert_allclose(detect_reversals(T, tab[:, 1]), [0.2, 0.6, 1.0, 1.4, 1.8], rtol=0, atol=1e-12)


def test_detect_reversals_interpolates_and_skips_holds():
    # sampled cosine: zero crossings at 0.25 + 0.5 k s (sample values 6e-17 at the crossings)
    np.testing.assert_allclose(detect_reversals(T, np.cos(2 * np.pi * T)), [0.25, 0.75, 1.25, 1.75], atol=1e-12)
    # off-grid crossings of a sine at t0 + 0.5 k s: linear interpolation is accurate to ~1e-10 s
    t0 = 0.1234567
    np.testing.assert_allclose(detect_reversals(T, np.sin(2 * np.pi * (T - t0))), t0 + 0.5 * np.arange(4), atol=1e-9)
    # a sign flip without a zero sample: reversal half-way between the samples
    assert detect_reversals([0.0, 1e-3, 2e-3], [1.0, 1.0, -1.0]).tolist() == pytest.approx([1.5e-3], abs=1e-15)
    # +1, a 0.2-s hold at zero, then -1: a hold, not a reversal, unless the gap is allowed
    v = np.where(T < 0.5, 1.0, np.where(T < 0.7, 0.0, -1.0))
    assert detect_reversals(T, v).size == 0
    np.testing.assert_allclose(detect_reversals(T, v, max_gap=0.5), [0.499 + 0.201 / 2], atol=1e-12)
    # tol: a wiggle below tol is ignored
    assert detect_reversals([0.0, 1e-3, 2e-3, 3e-3], [1.0, -1e-9, 1.0, 1.0], tol=1e-6).size == 0
    assert detect_reversals([0.0, 1e-3, 2e-3, 3e-3], [1.0, -1e-9, 1.0, 1.0]).size == 2
    assert detect_reversals([0.0], [1.0]).size == 0
    with pytest.raises(ValueError):
        detect_reversals([0.0, 1.0], [1.0])


def _triangle_traj() -> Trajectory:
    tab = _triangle_table()
    e = np.zeros(len(T))
    e[650] = 3e-6  # 50 ms after the reversal at 0.6 s
    e[1100] = -4e-6  # 100 ms after the reversal at 1.0 s
    e[900] = 5e-6  # t = 0.9 s: outside every window [t_r, t_r + 0.2]
    e[100] = 1e-5  # t = 0.1 s: before the first reversal
    return Trajectory.from_arrays(T, tab[:, 0] - e, tab[:, 0], v_ref=tab[:, 1], v=tab[:, 1])


def test_reversal_peak_and_rms_error():
    tr = _triangle_traj()
    assert reversal_peak_error(tr) == pytest.approx(4e-6, rel=1e-12)
    # five windows [0.2,0.4], [0.6,0.8], ..., [1.8,2.0] of 201 samples each
    assert reversal_rms_error(tr) == pytest.approx(5e-6 / math.sqrt(1005), rel=1e-9)
    # given reversal times
    assert reversal_peak_error(tr, [0.6]) == pytest.approx(3e-6, rel=1e-12)
    assert reversal_rms_error(tr, [0.6]) == pytest.approx(3e-6 / math.sqrt(201), rel=1e-9)
    assert reversal_peak_error(tr, 0.6, window=0.049) == 0.0  # the spike at 0.65 s is outside
    assert reversal_peak_error(tr, [0.6], window=0.05) == pytest.approx(3e-6, rel=1e-12)  # edge included
    # overlapping windows count each sample once: [0.6, 0.8] and [0.65, 0.85] -> 251 samples
    assert reversal_rms_error(tr, [0.6, 0.65]) == pytest.approx(3e-6 / math.sqrt(251), rel=1e-9)
    # a reversal past the end is ignored; none at all raises
    assert reversal_peak_error(tr, [0.6, 5.0]) == pytest.approx(3e-6, rel=1e-12)
    with pytest.raises(ValueError, match="reversal"):
        reversal_peak_error(tr, [5.0])
    with pytest.raises(ValueError, match="window"):
        reversal_rms_error(tr, window=0.0)
    flat = Trajectory.from_arrays(T, np.zeros(len(T)), np.zeros(len(T)))
    with pytest.raises(ValueError, match="reversal"):
        reversal_rms_error(flat)


def test_triangle_task_metrics():
    tr = _triangle_traj()
    m = task_metrics("triangle", tr)
    assert list(m) == list(TASK_METRIC_KEYS["triangle"])
    assert m["reversal_peak_error"] == pytest.approx(4e-6, rel=1e-12)
    assert m["reversal_rms_error"] == pytest.approx(5e-6 / math.sqrt(1005), rel=1e-9)
    assert m["max_error"] == pytest.approx(5e-6, rel=1e-12)  # the 0.9-s spike counts here
    assert m["rms_error_full"] == pytest.approx(math.sqrt((9 + 16 + 25 + 100) * 1e-12 / 2001), rel=1e-9)
    assert m["stuck_fraction"] == 0.0  # v = v_ref
    assert m[primary_metric("triangle")] == m["reversal_peak_error"]


# ----- control effort --------------------------------------------------------------------------
SPR = 51200
Q_U = 2 * np.pi / SPR / 18000.0  # controller output of one stepper pulse


def test_total_variation_and_pulses_of_a_staircase():
    n = np.array([0, 1, 1, 3, 3, 2, 2, 5, -1])  # pulses: 1 + 2 + 1 + 3 + 6 = 13
    t = np.arange(len(n)) * DT
    tr = Trajectory.from_arrays(t, np.zeros(len(n)), np.zeros(len(n)), u=n * Q_U, steps_per_rev=SPR)
    assert control_total_variation(tr) == pytest.approx(13 * Q_U, rel=1e-12)
    assert stepper_pulses(tr) == 13.0
    # a sub-pulse jitter of +-0.3 pulse adds variation but no pulse
    jitter = 0.3 * Q_U * (-1.0) ** np.arange(len(n))
    trj = Trajectory.from_arrays(t, np.zeros(len(n)), np.zeros(len(n)), u=n * Q_U + jitter, steps_per_rev=SPR)
    assert stepper_pulses(trj) == 13.0
    tv_expected = np.sum(np.abs(np.diff(np.r_[0.0, n * Q_U + jitter])))
    assert control_total_variation(trj) == pytest.approx(tv_expected, rel=1e-12)
    # without the reset sample, the first move from u = 0 still counts
    tr2 = Trajectory.from_arrays(t[1:], np.zeros(8), np.zeros(8), u=n[1:] * Q_U, steps_per_rev=SPR)
    assert control_total_variation(tr2) == pytest.approx(13 * Q_U, rel=1e-12)
    assert stepper_pulses(tr2) == 13.0
    assert control_total_variation(tr2, u_init=n[1] * Q_U) == pytest.approx(12 * Q_U, rel=1e-12)
    assert stepper_pulses(tr2, u_init=n[1] * Q_U) == 12.0
    # coarser stepper given explicitly: 12800 steps/rev is 4 microsteps per step
    assert stepper_pulses(tr, steps_per_rev=12800) == float(np.sum(np.abs(np.diff(np.floor(n / 4 + 0.5)))))
    m = task_metrics("step", tr)
    assert m["stepper_pulses"] == 13.0 and m["control_tv"] == pytest.approx(13 * Q_U, rel=1e-12)


def test_pulses_round_half_up_like_the_plant():
    # k4 = 2 pi, one step per rev: k4 u / q = u exactly; 0.5 -> 1, -0.5 -> 0 (floor(x + 0.5))
    tr = Trajectory.from_arrays([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], u=[0.5, -0.5], steps_per_rev=1, k4=2 * math.pi)
    assert stepper_pulses(tr) == 2.0
    assert stepper_pulses(tr, k4=4 * math.pi) == 3.0  # n = [1, -1]: |1 - 0| + |-1 - 1|
    tr_ct = Trajectory.from_arrays([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], u=[0.5, -0.5])
    with pytest.raises(ValueError, match="continuous"):
        stepper_pulses(tr_ct)
    with pytest.raises(ValueError, match="steps_per_rev"):
        stepper_pulses(tr_ct, steps_per_rev=0)


def test_pulses_with_doubled_gear():
    # k4 = 4 pi: n = floor(2 u + 0.5) = [1, -1] -> |1 - 0| + |-1 - 1| = 3
    tr = Trajectory.from_arrays([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], u=[0.5, -0.5], steps_per_rev=1, k4=4 * math.pi)
    assert stepper_pulses(tr) == 3.0
    assert control_total_variation(tr) == 1.5


# ----- task sets, termination, table -----------------------------------------------------------
def test_tables_are_consistent():
    assert set(METRIC_UNITS) == set(METRIC_DESCRIPTIONS)
    for task, keys in TASK_METRIC_KEYS.items():
        assert len(set(keys)) == len(keys)
        assert set(keys) <= set(METRIC_UNITS)
        assert "iae" in keys and "terminated" in keys
        assert primary_metric(task) in keys
    assert set(PRIMARY_METRICS) == set(TASK_METRIC_KEYS) == {"step", "ramp", "triangle", "tracking", "microstep"}
    assert PRIMARY_METRICS == {
        "step": "p2p_post_load",
        "ramp": "max_error",
        "triangle": "reversal_peak_error",
        "tracking": "iae",
        "microstep": "iae_settled",
    }
    assert METRIC_UNITS["iae"] == "m*s" and METRIC_UNITS["v_ripple"] == "m/s" and METRIC_UNITS["terminated"] == "1"
    with pytest.raises(ValueError, match="unknown task"):
        primary_metric("sine")
    with pytest.raises(ValueError, match="unknown task"):
        task_metrics("sine", const_error_traj(1e-6))
    for name in M.__all__:
        assert hasattr(M, name), name


def test_every_task_returns_floats_under_stable_keys():
    tr = const_error_traj(1e-6, v_ref=np.full(len(T), 5e-5), v=np.full(len(T), 5e-5))
    for task, keys in TASK_METRIC_KEYS.items():
        m = task_metrics(task, tr)
        assert tuple(m) == keys
        assert all(type(v) is float for v in m.values())
        assert m["iae"] == pytest.approx(2e-6, rel=1e-12)
        assert m["rms_error"] == pytest.approx(1e-6, rel=1e-12)
        assert m["terminated"] == 0.0


def test_terminated_episode():
    n = 351  # terminated at 0.35 s
    infos = [_info(k, x=0.0, x_ref=1e-4, v=0.0, u=0.0) for k in range(n)]
    infos[-1].update(x=0.02, termination_reason="position_limit")
    tr = Trajectory.from_infos(infos)
    m = task_metrics("step", tr)
    assert m["terminated"] == 1.0 and m["t_end"] == pytest.approx(0.35)
    assert m["max_error"] == pytest.approx(0.02 - 1e-4, rel=1e-12)
    assert m["p2p_pre_load"] == pytest.approx(0.02, rel=1e-12)  # [0.3, 0.35] holds the jump
    assert math.isnan(m["p2p_post_load"]) and math.isnan(m["mean_error_post_load"])
    assert not math.isnan(m["mean_error_pre_load"])
    # non-finite state at termination: metrics are nan, the flag is still set
    infos[-1].update(x=float("nan"), termination_reason="non_finite")
    m2 = task_metrics("ramp", Trajectory.from_infos(infos))
    assert m2["terminated"] == 1.0 and math.isnan(m2["max_error"])
    assert math.isnan(m2["stuck_fraction"])  # v_ref = 0 throughout


def test_docstrings_carry_units():
    for name in M.__all__:
        obj = getattr(M, name)
        if callable(obj) and not isinstance(obj, type):
            doc = obj.__doc__ or ""
            assert "[" in doc and "]" in doc, f"{name} docstring has no unit"


def test_no_gymnasium_import():
    code = "import sys, dhc_bench.eval.metrics; sys.exit('gymnasium' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], cwd=str(Path(__file__).parents[1])).returncode == 0
