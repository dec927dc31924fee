"""The adaptive LuGre servo: its documented equations, its projection, its knowledge, whole episodes."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import dhc_env
from dhc_bench.agents.adaptive_servo import SERVO_GAINS, AdaptiveServoController, AdaptiveServoGains
from dhc_bench.agents.base import PlantModel, Signals, plant_model
from dhc_bench.eval.rollout import rollout
from dhc_env import OBS_SCALES

FRICTIONLESS = {"Fc": 0.0, "Fs": 0.0, "sigma0": 0.0, "sigma1": 0.0}


def v1_model() -> PlantModel:
    return plant_model(gym.make("DHC-Step-v1"))


def obs_of(**sig: float) -> np.ndarray:
    vals = [sig.get(k, 0.0) for k in Signals.__dataclass_fields__]
    return (np.array(vals) / OBS_SCALES).astype(np.float32)


def hand_steps(model: PlantModel, g: AdaptiveServoGains, rows: list[Signals], final: dict | None = None) -> list[float]:
    """The class Notes' equations, written out step by step (Euler p_hat, exact z, projected Euler theta)."""
    c, f, dt, d = model.cylinder, model.friction, model.dt, model.delay
    kqk = c.kq * c.k1 * c.k4
    G = c.Kce / (c.A * kqk)
    Gd = (c.V0 / c.beta) / (c.A * kqk)
    nominal = np.array([f.sigma2, f.sigma0, f.sigma1])
    th = g.init_scale * nominal
    z0 = z1 = integ = p_hat = 0.0
    past = [0.0] * d
    out = []
    for s in rows:
        x_r = s.x_ref + g.preview * dt * s.v_ref
        v_r = s.v_ref + g.preview * dt * s.a_ref
        e = s.error
        if s.v_ref != 0.0:
            integ += c.k3 * e * dt
        vd = v_r + g.v_e * math.tanh(g.lam * e / g.v_e)
        e2 = s.v - vd
        gv = f.Fc + (f.Fs - f.Fc) * math.exp(-((vd / f.vs) ** 2))
        a = abs(vd) * f.sigma0 / gv
        phi = np.array([vd, z0, vd - a * z1])
        f_hat = float(th @ phi)
        dz0 = vd - a * z0 - g.k0 * e2
        f_ff = f_hat + s.F_L + c.m * s.a_ref
        u = g.Kp * c.k3 * e + g.Ki * integ + g.Kd * c.k3 * (s.v_ref - s.v)
        u += (c.k2 / c.k4) * x_r + c.A * v_r / kqk + G * f_ff + g.lead * Gd * th[1] * dz0
        if d > 0:  # p_hat one period ahead under the output in flight, then the damping
            p_hat += dt * (c.beta / c.V0) * (c.kq * c.k1 * (c.k4 * past[0] - c.k2 * s.x) - c.Kce * p_hat - c.A * s.v)
            u -= g.k_pf * (p_hat - f_ff / c.A) / kqk
            past = [*past[1:], u]
        else:  # no delay: the damping at p_hat of now, then p_hat advances under this whole output
            u -= g.k_pf * (p_hat - f_ff / c.A) / kqk
            p_hat += dt * (c.beta / c.V0) * (c.kq * c.k1 * (c.k4 * u - c.k2 * s.x) - c.Kce * p_hat - c.A * s.v)
        # observers (exact for v_d, e2 held) and adaptation (projected Euler)
        b0, b1 = vd - g.k0 * e2, vd + g.k1 * a * e2
        ea = math.exp(-a * dt)
        z0 = b0 / a + (z0 - b0 / a) * ea
        z1 = b1 / a + (z1 - b1 / a) * ea
        if abs(e) < g.e_gate:
            gam = np.array([g.gamma2, g.gamma0, g.gamma1])
            th = np.clip(th - gam * phi * e2 * dt, g.bounds[0] * nominal, g.bounds[1] * nominal)
        out.append(u)
    if final is not None:
        final.update(sigma2=th[0], sigma0=th[1], sigma1=th[2], z0=z0, z1=z1, p_hat=p_hat)
    return out


def test_equals_documented_equations_on_hand_steps() -> None:
    model = v1_model()
    assert model.delay == 1
    ctrl = AdaptiveServoController(model)
    obs = [
        obs_of(error=2e-7, x_ref=1.0e-5, v_ref=5e-5, a_ref=0.0, x=0.98e-5, v=4.0e-5, p=1e5, F_L=3.0),
        obs_of(error=-1e-7, x_ref=1.005e-5, v_ref=5e-5, a_ref=0.0, x=1.015e-5, v=6.0e-5, p=2e5, F_L=2.0),
        obs_of(error=3e-7, x_ref=1.01e-5, v_ref=-5e-5, a_ref=0.0, x=0.98e-5, v=1.0e-5, p=1.5e5, F_L=1.0),
        obs_of(error=4e-6, x_ref=1.0e-4, v_ref=0.0, a_ref=0.0, x=0.96e-4, v=-2.0e-5, p=0.0, F_L=102.0),
    ]
    rows = [Signals.from_obs(o) for o in obs]
    final: dict = {}
    expected = hand_steps(model, SERVO_GAINS, rows, final)
    got = [ctrl.predict(o, episode_start=(k == 0))[0][0] for k, o in enumerate(obs)]
    np.testing.assert_allclose(got, np.float32(np.array(expected) / model.action_scale), rtol=1e-6, atol=0)
    # the internal state after the steps: observers, estimates (the adaptation ran) and p_hat
    est = ctrl.estimates
    for k, v in final.items():
        assert est[k] == pytest.approx(v, rel=1e-12, abs=1e-300), k
    assert est["sigma0"] != model.friction.sigma0 and est["p_hat"] != 0.0


def test_ablations_remove_their_terms() -> None:
    model = v1_model()
    o = obs_of(error=2e-7, x_ref=1e-5, v_ref=5e-5, x=0.98e-5, v=4e-5, F_L=3.0)
    full = AdaptiveServoController(model).predict(o, episode_start=True)[0][0]
    no_fric = AdaptiveServoController(model, friction=False).predict(o, episode_start=True)[0][0]
    fixed = AdaptiveServoController(model, adapt=False)
    fixed.predict(o, episode_start=True)
    fixed.predict(o)
    assert fixed.estimates["sigma0"] == model.friction.sigma0  # adaptation off: estimates stay put
    assert abs(full - no_fric) * model.action_scale > 1e-7  # the friction feed-forward is hundreds of N


def test_estimates_stay_in_projection_bounds() -> None:
    model = v1_model()
    f = model.friction
    ctrl = AdaptiveServoController(model, gamma0=1e24, gamma1=1e16, gamma2=1e14)  # drive them to the bounds
    lo, hi = SERVO_GAINS.bounds
    rng = np.random.default_rng(0)
    hit = set()
    for k in range(400):
        sig = {
            "error": rng.uniform(-4e-6, 4e-6),
            "v_ref": rng.choice([-5e-5, 0.0, 5e-5]),
            "v": rng.uniform(-2e-4, 2e-4),
            "x": 1e-5,
            "x_ref": 1e-5,
        }
        ctrl.predict(obs_of(**sig), episode_start=(k == 0))
        est = ctrl.estimates
        for name, nom in (("sigma0", f.sigma0), ("sigma1", f.sigma1), ("sigma2", f.sigma2)):
            assert lo * nom <= est[name] <= hi * nom, (k, name, est[name])
            if est[name] in (lo * nom, hi * nom):
                hit.add(name)
    assert hit == {"sigma0", "sigma1", "sigma2"}  # every bound was reached and held


def test_estimates_in_bounds_over_a_drifting_episode() -> None:
    lo, hi = SERVO_GAINS.bounds
    ep = rollout(
        AdaptiveServoController,
        "DHC-Triangle-v1",
        seed=300,
        env_kwargs={"drift": "warmup"},
        record=lambda c: c.estimates,
    )
    nom = v1_model().friction
    for name, n in (("sigma0", nom.sigma0), ("sigma1", nom.sigma1), ("sigma2", nom.sigma2)):
        series = ep.extras[name]
        assert np.all((series >= lo * n) & (series <= hi * n))
    assert ep.extras["sigma0"][-1] > nom.sigma0  # warm-up raises the friction: sigma0-hat follows it up


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"friction": {"Fs": 1200.0, "Fc": 600.0, "sigma0": 3e9}, "drift": "warmup"},
        {"cylinder": {"beta": 4.9e8, "m": 750.0}, "delay": 2},
        {"friction": FRICTIONLESS},
        {"sensing": "ideal", "delay": 0},
    ],
)
def test_told_only_the_nominal_model(kwargs: dict) -> None:
    env = gym.wrappers.TimeLimit(gym.make("DHC-Ramp-v1", **kwargs), 50)
    ctrl = AdaptiveServoController(env)
    catalogue = gym.make("DHC-Step-v1").unwrapped.nominal
    assert ctrl.model == catalogue
    assert ctrl.theta_nominal == (catalogue.friction.sigma2, catalogue.friction.sigma0, catalogue.friction.sigma1)
    assert ctrl.describe()["told"] == "nominal (catalogue) model"
    assert ctrl.describe()["knows"].startswith("nominal hydraulic and LuGre parameters")
    vec = gym.make_vec("DHC-Ramp-v1", num_envs=2, **kwargs)
    assert AdaptiveServoController(vec).model == catalogue


def test_card_and_errors() -> None:
    card = AdaptiveServoController(v1_model()).describe()
    assert {"name", "observes", "knows", "gains", "delay_margin", "tuning"} <= set(card)
    assert "p" not in card["observes"]  # the pressure transducer is not read by default
    assert card["gains"]["lam"] == SERVO_GAINS.lam
    with pytest.raises(ValueError, match="unknown AdaptiveServoController gain"):
        AdaptiveServoController(v1_model(), lamda=3.0)
    with pytest.raises(ValueError, match="v_e must be a finite number > 0"):
        AdaptiveServoGains(v_e=0.0)
    with pytest.raises(ValueError, match="bounds"):
        AdaptiveServoGains(bounds=(1.5, 3.0))
    with pytest.raises(dataclasses.FrozenInstanceError):
        SERVO_GAINS.lam = 1.0  # type: ignore[misc]


@pytest.mark.parametrize("env_id", [*dhc_env.V1_IDS, "DHC-Tracking-v1"])
def test_v1_episode_without_termination(env_id: str) -> None:
    ep = rollout(AdaptiveServoController, env_id, seed=300)
    assert not ep.terminated, ep.termination_reason
    assert len(ep.infos) == 2001


@pytest.mark.parametrize("env_id", dhc_env.V1_IDS)
def test_frictionless_episode_without_termination(env_id: str) -> None:
    def make(env: gym.Env) -> AdaptiveServoController:
        nominal = plant_model(env)
        return AdaptiveServoController(
            env, model=dataclasses.replace(nominal, friction=nominal.friction.replace(**FRICTIONLESS))
        )

    ep = rollout(make, env_id, seed=300, env_kwargs={"friction": FRICTIONLESS})
    assert not ep.terminated, ep.termination_reason
    err = np.array([i["x_ref"] - i["x"] for i in ep.infos[200:]])
    assert np.max(np.abs(err)) < 5e-6  # tracks within a few um: a stable loop, not an oscillation


def test_every_gain_documented_with_unit_and_default() -> None:
    import inspect
    import re

    doc = inspect.getdoc(AdaptiveServoGains) or ""
    for f in dataclasses.fields(AdaptiveServoGains):
        m = re.search(rf"^{f.name} : .*?\n((?:    .*\n?)+)", doc, flags=re.M)
        assert m, f"AdaptiveServoGains.{f.name} is not documented"
        assert "[" in m.group(1) and "Default" in m.group(1), f"AdaptiveServoGains.{f.name}: no unit or default"


# ----- the delay-0 path (exact suite) ------------------------------------------------------------
_ENTRIES = {
    "standard": "leaderboard/entries/adaptive-lugre-servo-v1-sensors-20261218T020543-ffc00b44.json",
    "heldout": "leaderboard/entries/adaptive-lugre-servo-v1-sensors-20261218T020556-e701da1d.json",
}


@pytest.mark.parametrize(
    ("suite", "cell"),
    [
        ("standard", ("DHC-Step-v1", "none", 0)),
        ("standard", ("DHC-Ramp-v1", "random", 3)),
        ("standard", ("DHC-Triangle-v1", "wear", 0)),
        ("heldout", ("DHC-Step-v1", "delay_2", 0)),
        ("heldout", ("DHC-Triangle-v1", "delay_2", 0)),
    ],
)
def test_delay_one_and_two_reproduce_the_stored_entries_exactly(suite: str, cell: tuple) -> None:
    """The delay-0 fix leaves delay >= 1 bit for bit: the stored rows (made before it) are re-run exactly."""
    import json
    from pathlib import Path

    from dhc_bench.eval.suite import SUITES, Cell, run_cell

    root = Path(__file__).resolve().parent.parent
    rows = {
        (r["env_id"], r["scenario"], r["seed"]): r for r in json.loads((root / _ENTRIES[suite]).read_text())["results"]
    }
    c = Cell(*cell)
    assert SUITES[suite].env_kwargs_for(c).get("delay", 1) >= 1
    got = run_cell(AdaptiveServoController, SUITES[suite], c).to_dict()
    assert got["metrics"] == rows[cell]["metrics"]
    assert got["total_reward"] == rows[cell]["total_reward"]


def test_delay_zero_equals_documented_equations_on_hand_steps() -> None:
    """With no delay the damping uses p_hat of now, and p_hat then advances under the whole output."""
    model = plant_model(gym.make("DHC-Step-v1", sensing="ideal", delay=0, version=0))
    assert model.delay == 0
    ctrl = AdaptiveServoController(model)
    obs = [
        obs_of(error=2e-7, x_ref=1.0e-5, v_ref=5e-5, a_ref=0.0, x=0.98e-5, v=4.0e-5, p=1e5, F_L=3.0),
        obs_of(error=-1e-7, x_ref=1.005e-5, v_ref=5e-5, a_ref=0.0, x=1.015e-5, v=6.0e-5, p=2e5, F_L=2.0),
        obs_of(error=3e-7, x_ref=1.01e-5, v_ref=-5e-5, a_ref=0.0, x=0.98e-5, v=1.0e-5, p=1.5e5, F_L=1.0),
        obs_of(error=4e-6, x_ref=1.0e-4, v_ref=0.0, a_ref=0.0, x=0.96e-4, v=-2.0e-5, p=0.0, F_L=102.0),
    ]
    final: dict = {}
    expected = hand_steps(model, SERVO_GAINS, [Signals.from_obs(o) for o in obs], final)
    got = [ctrl.predict(o, episode_start=(k == 0))[0][0] for k, o in enumerate(obs)]
    np.testing.assert_allclose(got, np.float32(np.array(expected) / model.action_scale), rtol=1e-6, atol=0)
    assert ctrl.estimates["p_hat"] == pytest.approx(final["p_hat"], rel=1e-12) and final["p_hat"] != 0.0


def test_delay_zero_ramp_tracks_within_a_micrometre() -> None:
    """On the exact suite's ramp (exact signals, no delay) the servo tracks within 1 um (was 2.9 mm before the fix)."""
    from dhc_bench.eval.suite import SUITES, Cell, run_cell

    got = run_cell(AdaptiveServoController, SUITES["standard-exact"], Cell("DHC-Ramp-v1", "none", 0))
    assert not got.terminated
    assert got.metrics["max_error"] < 1e-6
