"""The generated kernel layout (dhc_env.layout) and the one Stribeck curve (dhc_env.params.stribeck).

The layout numbers the packed parameter row, the info buffer and the kernel's scratch arrays from
the field tuples; these tests check it is consistent (every field one column, no overlap, the sizes
the kernel allocates, the info dict's keys), that the numbered constants the kernels read are the
layout's, and that a new drifting friction parameter needs no edit outside ``params.py`` to be
packed, drifted and reported (a fixture adds one to a copy of the package).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numba as nb
import numpy as np
import pytest

import dhc_env
from dhc_env import core, plant
from dhc_env.config import EnvConfig
from dhc_env.drift import DRIFT_FIELDS, HYDRAULIC_FIELDS, SENSING_DRIFT_FIELDS
from dhc_env.layout import (
    INFO_EXTRAS,
    INFO_SCALARS,
    KERNEL,
    PLANT_CONSTANTS,
    SENSING_CONSTANTS,
    KernelLayout,
    Layout,
    kernel_layout,
)
from dhc_env.params import FRICTION_FIELDS, CylinderParams, LuGreParams, SensingParams, stribeck

EXTENDED = (*FRICTION_FIELDS, "Fv")  # a new drifting friction parameter


def _coverage(layout: Layout) -> np.ndarray:
    """How many blocks of ``layout`` claim each row."""
    count = np.zeros(layout.size, dtype=int)
    for name, width in zip(layout.names, layout.widths, strict=True):
        count[layout[name] : layout[name] + width] += 1
    return count


def _check_kernel_layout(lay: KernelLayout) -> None:
    """Every field one column (and every info value one row), none shared, none unclaimed."""
    assert (_coverage(lay.param) == 1).all()
    assert (_coverage(lay.info) == 1).all()
    for name in lay.drift_fields + PLANT_CONSTANTS + SENSING_CONSTANTS:
        assert name in lay.param, name
    assert len(set(lay.param_columns.values())) == len(lay.drift_fields)
    assert list(lay.param_columns) == list(lay.drift_fields)
    for group in (lay.friction, lay.hydraulic, lay.sensing):  # each group one block, in order
        cols = [lay.param[n] for n in group]
        assert cols == list(range(cols[0], cols[0] + len(group)))
    # the reported block (friction then hydraulics) is in the same order in both arrays
    rep = lay.reported
    for j, name in enumerate(lay.friction + lay.hydraulic):
        assert lay.param[name] == rep.start + j
        assert lay.info[name] == lay.info[lay.friction[0]] + j
    assert list(lay.info.names[: len(lay.info_columns)]) == list(lay.info_columns)
    assert lay.info.size == len(lay.info_columns) + sum(w for _, w in INFO_EXTRAS)


def _expected_info(lay: KernelLayout, values: list[float]) -> dict:
    """The info dict of a buffer column, built by hand from the layout's row numbers."""
    info = {k: values[lay.info[k]] for k in INFO_SCALARS}
    info["friction"] = {k: values[lay.info[k]] for k in lay.friction}
    info["hydraulics"] = {k: values[lay.info[k]] for k in lay.hydraulic}
    return info


# ----- the package's layout -------------------------------------------------------------------------
def test_every_field_has_exactly_one_column() -> None:
    _check_kernel_layout(KERNEL)
    assert KERNEL.drift_fields == DRIFT_FIELDS
    assert (KERNEL.friction, KERNEL.hydraulic, KERNEL.sensing) == (
        FRICTION_FIELDS,
        HYDRAULIC_FIELDS,
        SENSING_DRIFT_FIELDS,
    )


def test_kernel_constants_are_the_layouts_plain_ints() -> None:
    """The module constants numba freezes are the layout's numbers, as plain ints."""
    named = {
        "A": plant.I_A, "V0": plant.I_V0, "beta": plant.I_BETA, "m": plant.I_M, "kq": plant.I_KQ,
        "Kce": plant.I_KCE, "k1": plant.I_K1, "k2": plant.I_K2, "k4": plant.I_K4, "x_v_max": plant.I_XVMAX,
        "q_theta": plant.I_QTHETA, "Fc": plant.I_FC, "Fs": plant.I_FS, "vs": plant.I_VS, "sigma0": plant.I_S0,
        "sigma1": plant.I_S1, "sigma2": plant.I_S2, "kc": plant.I_KC, "ctp": plant.I_CTP, "ps": plant.I_PS,
        "Cd_w": plant.I_CDW, "rho": plant.I_RHO, "x_resolution": plant.I_XQ, "x_noise": plant.I_XN,
        "p_resolution": plant.I_PQ, "p_noise": plant.I_PN, "load_noise": plant.I_FN, "load_offset": plant.I_FO,
        "obs_alpha": plant.I_OA, "obs_beta": plant.I_OB,
    }  # fmt: skip
    assert sorted(named) == sorted(KERNEL.param.names)  # every column has its constant
    for name, col in named.items():
        assert type(col) is int and col == KERNEL.param[name], name
    assert plant.NPARAM == KERNEL.param.size and plant.PARAM_COLUMNS == KERNEL.param_columns
    assert plant.FRICTION_COLS == slice(plant.I_FC, plant.I_S2 + 1)
    info = {
        "t": core.B_T, "x": core.B_X, "v": core.B_V, "p": core.B_P, "z": core.B_Z, "F_f": core.B_FF,
        "u": core.B_U, "x_ref": core.B_XREF, "v_ref": core.B_VREF, "F_L": core.B_FL,
        "Fc": core.B_FRIC, "beta": core.B_HYD, "reward": core.B_REWARD, "reason": core.B_REASON,
        "action": core.B_ACTION, "load": core.B_LOAD, "noise": core.B_NOISE,
    }  # fmt: skip
    for name, row in info.items():
        assert type(row) is int and row == KERNEL.info[name], name
    assert core.NBUF == KERNEL.info.size and core.INFO_COLUMNS == KERNEL.info_columns


def test_lane_scratch_and_config_rows_do_not_overlap() -> None:
    lanes = plant._LANE
    assert (_coverage(lanes) == 1).all() and plant._NSCRATCH == lanes.size
    consts = (plant._X, plant._V, plant._P, plant._Z, plant._TH, plant._FL, plant._K1, plant._K2, plant._XM)
    consts += (plant._FC, plant._DF, plant._VS, plant._S0, plant._S1, plant._S2, plant._A, plant._M, plant._BV)
    consts += (plant._KQ, plant._KCE, plant._RATE, plant._EXP, plant._XS, plant._VST, plant._PS, plant._ZS)
    consts += (plant._V2, plant._V3)
    stages = (plant._D1, plant._D2, plant._D3, plant._D4)
    rows = list(consts) + [d + k for d in stages for k in range(3)]  # a stage's dv, dp, dz
    assert sorted(rows) == list(range(lanes.size))
    cfg = core._CFG
    assert (_coverage(cfg) == 1).all() and core.NCFG == cfg.size
    cfg_rows = [core.C_DT, core.C_NSUB, core.C_METHOD, core.C_XLIM, core.C_PS, core.C_DRIFT, core.C_NOISE]
    cfg_rows += [core.C_STD + k for k in range(3)] + [core.C_SENSE, core.C_HYDRIFT]
    assert sorted(cfg_rows) == list(range(cfg.size))


def test_sizes_match_the_arrays_the_kernel_allocates() -> None:
    batch = core.Batch(EnvConfig.create(task="step", drift="randomized", version=1), n=3)
    assert batch.prm.shape == (3, KERNEL.param.size)
    assert batch.buf.shape == (KERNEL.info.size, 3)
    assert batch.cfg.shape == (core._CFG.size,)
    assert batch.drift.shape[2] == len(batch.config.drift.columns)
    assert list(batch.dcols) == [KERNEL.param[k] for k in batch.config.drift.columns]


def test_pack_params_puts_each_value_in_its_named_column() -> None:
    cyl = CylinderParams(steps_per_rev=51200)
    fric = LuGreParams(Fc=300.0, Fs=700.0, vs=2e-3, sigma0=8e8, sigma1=1.2e5, sigma2=1500.0)
    sens = SensingParams()
    row = plant.pack_params(cyl, fric, 2, sens, 1e-3)[1]
    assert row.shape == (KERNEL.param.size,)
    alpha, beta = sens.observer_gains(1e-3)
    derived = {"q_theta": 2 * math.pi / 51200, "Cd_w": cyl.Cd * cyl.w, "obs_alpha": alpha, "obs_beta": beta}
    for name in KERNEL.param.names:
        if name in derived:
            want = derived[name]
        else:
            src = fric if name in FRICTION_FIELDS else cyl if hasattr(cyl, name) else sens
            want = getattr(src, name)
        assert row[KERNEL.param[name]] == want, name
    ideal = plant.pack_params(cyl, fric)[0]  # no sensing: every sensor column 0
    for name in SENSING_CONSTANTS:
        assert ideal[KERNEL.param[name]] == 0.0, name


def test_info_dict_keys_and_values_come_from_the_layout() -> None:
    values = [float(j) for j in range(KERNEL.info.size)]
    assert KERNEL.info_dict(values) == _expected_info(KERNEL, values)
    assert list(KERNEL.info_dict(values)) == [*INFO_SCALARS, "friction", "hydraulics"]
    named = KERNEL.info_function(("", "first", "second"))  # the termination code names its reason
    values[KERNEL.info["reason"]] = 2.0
    assert named(values) == {**_expected_info(KERNEL, values), "termination_reason": "second"}
    values[KERNEL.info["reason"]] = 0.0
    assert named(values) == _expected_info(KERNEL, values)
    assert core._info_dict(values) == _expected_info(KERNEL, values)
    # the env's info after a drifted step: the drifted parameters of the packed row, by name
    env = gym.make("DHC-Step-v1", drift="randomized").unwrapped
    env.reset(seed=3)
    _, _, _, _, info = env.step(np.array([0.02], dtype=np.float32))
    prm = env._batch.prm[0]
    assert set(info) == {*INFO_SCALARS, "friction", "hydraulics"}
    for group, fields in (("friction", FRICTION_FIELDS), ("hydraulics", HYDRAULIC_FIELDS)):
        assert list(info[group]) == list(fields)
        for k in fields:
            assert info[group][k] == prm[KERNEL.param[k]], k
    nominal = env._batch.config.drift_nominal()
    assert info["hydraulics"]["beta"] != nominal["beta"]  # it did drift, so the check above saw drifted values


def test_info_dict_reports_the_configured_parameters_by_name() -> None:
    """Distinct friction and hydraulic values land under their own keys (a swapped column would not)."""
    fric = {"Fc": 310.0, "Fs": 720.0, "vs": 1.5e-3, "sigma0": 9e8, "sigma1": 1.3e5, "sigma2": 1700.0}
    cyl = {"beta": 6.5e8, "kc": 9e-11, "ctp": 6e-12, "ps": 6.8e6, "m": 520.0}
    env = gym.make("DHC-Ramp-v0", friction=fric, cylinder=cyl)
    _, info = env.reset(seed=0)
    assert info["friction"] == fric and info["hydraulics"] == cyl
    _, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
    assert info["friction"] == fric and info["hydraulics"] == cyl


def test_layout_refuses_a_field_given_twice() -> None:
    with pytest.raises(ValueError, match="'beta' is given twice"):
        kernel_layout(friction=(*FRICTION_FIELDS, "beta"))  # a friction field named like a hydraulic one
    with pytest.raises(ValueError, match="'x' is given twice"):
        kernel_layout(friction=(*FRICTION_FIELDS, "x"))  # collides with an info key
    with pytest.raises(ValueError, match="width of 'd' must be an integer >= 1"):
        Layout.of("a", ("d", 0))
    with pytest.raises(KeyError, match="'nope' is not in the layout"):
        KERNEL.param["nope"]
    with pytest.raises(ValueError, match="not consecutive"):
        KERNEL.param.span(("Fc", "sigma0"))


# ----- a new drifting friction parameter -------------------------------------------------------------
@pytest.fixture
def extended() -> KernelLayout:
    """The layout with a drifting friction parameter ``Fv`` appended to the friction fields."""
    return kernel_layout(friction=EXTENDED)


def test_extended_layout_gives_the_new_parameter_one_column(extended: KernelLayout) -> None:
    _check_kernel_layout(extended)
    assert extended.param.size == KERNEL.param.size + 1
    assert extended.info.size == KERNEL.info.size + 1
    fv = extended.param_columns["Fv"]
    assert fv == extended.param["sigma2"] + 1  # at the end of the friction block
    assert extended.reported.start <= fv < extended.reported.stop  # so it is copied into the info buffer
    assert set(extended.param_columns) == set(DRIFT_FIELDS) | {"Fv"}
    assert extended.info_columns == INFO_SCALARS + EXTENDED + HYDRAULIC_FIELDS
    values = [float(j) for j in range(extended.info.size)]
    info = extended.info_dict(values)
    assert info == _expected_info(extended, values)
    assert list(info["friction"]) == list(EXTENDED) and info["friction"]["Fv"] == extended.info["Fv"]


def _add_friction_parameter(package: Path) -> None:
    """Add a drifting friction parameter ``Fv`` [N] to a copy of ``dhc_env``: params.py only."""
    path = package / "params.py"
    src = path.read_text()
    edits = [
        (
            'FRICTION_FIELDS: tuple[str, ...] = ("Fc", "Fs", "vs", "sigma0", "sigma1", "sigma2")',
            'FRICTION_FIELDS: tuple[str, ...] = ("Fc", "Fs", "vs", "sigma0", "sigma1", "sigma2", "Fv")',
        ),
        (
            '    "sigma2": Range(0.0, 1e9, "N s/m"),\n',
            '    "sigma2": Range(0.0, 1e9, "N s/m"),\n    "Fv": Range(0.0, 1e6, "N"),\n',
        ),
        ("    sigma2: float = 2000.0\n", "    sigma2: float = 2000.0\n    Fv: float = 50.0\n"),
    ]
    for old, new in edits:
        assert src.count(old) == 1, f"params.py changed: no unique anchor {old!r}"
        src = src.replace(old, new)
    path.write_text(src)


_EXTENDED_RUN = """
import json, numpy as np, gymnasium as gym, dhc_env
from dhc_env.drift import DriftSpec, Profile
from dhc_env.plant import PARAM_COLUMNS, NPARAM
assert dhc_env.__file__.startswith({root!r}), dhc_env.__file__
drift = DriftSpec({{"Fv": Profile("linear", amplitude=1.0, duration=0.1)}})
out = {{"columns": PARAM_COLUMNS, "nparam": NPARAM}}
for name, kw in (("drifted", {{"drift": drift}}), ("plain", {{}})):
    env = gym.make("DHC-Step-v0", **kw)
    _, info = env.reset(seed=0)
    fv, xs = [info["friction"]["Fv"]], []
    for _ in range(120):
        _, _, _, _, info = env.step(np.array([0.01], dtype=np.float32))
        fv.append(info["friction"]["Fv"])
        xs.append(info["x"])
    out[name] = {{"Fv": fv, "x": xs, "keys": list(info["friction"])}}
print("RESULT " + json.dumps(out))
"""


@pytest.mark.slow
def test_new_friction_parameter_needs_only_params_py(tmp_path: Path) -> None:
    """``Fv`` added in params.py alone is packed, drifted and reported; nothing else moves.

    A copy of ``dhc_env`` with the edit runs in a subprocess (its own numba cache: it compiles the
    kernels once, about a minute). The parameter is inert (no physics reads it yet: that would be
    plant.py, then validation.py and docs/parameters.md, four files in all), so the trajectory is
    the unedited package's, bit for bit.
    """
    shutil.copytree(Path(dhc_env.__file__).parent, tmp_path / "dhc_env", ignore=shutil.ignore_patterns("__pycache__"))
    _add_friction_parameter(tmp_path / "dhc_env")
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "numba_cache")}
    code = _EXTENDED_RUN.format(root=str(tmp_path))
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        stdout, stderr = proc.communicate(timeout=900)  # a hang guard only (a cold compile takes ~1 min)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, stderr[-3000:]
    res = json.loads(next(line for line in stdout.splitlines() if line.startswith("RESULT "))[7:])
    lay = kernel_layout(friction=EXTENDED)
    assert res["columns"] == lay.param_columns and res["nparam"] == lay.param.size
    drifted, plain = res["drifted"], res["plain"]
    assert drifted["keys"] == list(EXTENDED)
    assert plain["Fv"] == [50.0] * 121  # nominal, reported at every step
    assert drifted["Fv"][0] == 50.0 and drifted["Fv"][-1] == pytest.approx(100.0)  # the linear drift to 2x
    assert np.all(np.diff(drifted["Fv"]) >= 0) and len(set(drifted["Fv"])) > 90
    # the unedited package, same steps: the inert parameter changes nothing
    ref = gym.make("DHC-Step-v0")
    ref.reset(seed=0)
    xs = [ref.step(np.array([0.01], dtype=np.float32))[4]["x"] for _ in range(120)]
    assert plain["x"] == xs and drifted["x"] == xs


# ----- one Stribeck curve ----------------------------------------------------------------------------
@nb.njit(cache=False)
def _stribeck_compiled(v, fc, fs, vs):
    return stribeck(v, fc, fs, vs)


def test_stribeck_is_the_same_function_in_python_and_in_numba() -> None:
    rng = np.random.default_rng(0)
    v = np.concatenate([[0.0, -0.0, 1e-3, -1e-3, 5e-5, 0.3], rng.normal(0.0, 2e-3, 200)])
    for vi in v:
        fc, fs, vs = 400.0 * rng.uniform(0.5, 2), 800.0 * rng.uniform(0.5, 2), 1e-3 * rng.uniform(0.3, 3)
        py = stribeck(float(vi), fc, fs, vs)
        assert py == _stribeck_compiled(float(vi), fc, fs, vs)
        assert py == fc + (fs - fc) * math.exp(-((vi / vs) ** 2))
    assert stribeck(0.0, 400.0, 800.0, 1e-3) == 800.0  # stiction at rest
    assert stribeck(1.0, 400.0, 800.0, 1e-3) == 400.0  # Coulomb in sliding


def test_lugre_curve_and_kernel_rate_use_stribeck() -> None:
    fric = LuGreParams()
    v = np.array([-2e-3, -1e-4, 0.0, 5e-5, 1e-3, 1e-2])
    curve = np.array([stribeck(x, fric.Fc, fric.Fs, fric.vs) for x in v])
    np.testing.assert_array_equal(fric.g(v), curve / fric.sigma0)
    np.testing.assert_array_equal(fric.steady_state_force(v), np.sign(v) * curve + fric.sigma2 * v)
    for x, c in zip(v, curve, strict=True):
        rate = plant._bristle_rate(float(x), fric.Fc, fric.Fs, fric.vs, fric.sigma0)
        assert rate == abs(x) * fric.sigma0 / c
