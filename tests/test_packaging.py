"""The wheel ships everything the command line needs, under the names ``dhc_env`` and ``dhc_bench`` only.

The wheel is built from a copy of the source tree (``pip wheel --no-deps --no-build-isolation``)
and installed without dependencies into a fresh venv that sees the test environment's
dependencies through a ``.pth`` line (not its ``.pth`` files: the editable install stays out),
then ``dhc-bench demo`` runs from an unrelated working directory holding an ``eval.py`` and an
``agents/`` folder.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from importlib.metadata import version
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ZOO = sorted(p.name for p in (REPO / "agents" / "zoo").iterdir() if (p / "agent.json").is_file())
SHIPPED_LIST = REPO / "leaderboard" / "shipped.txt"
ENTRIES = sorted(n.strip() for n in SHIPPED_LIST.read_text().splitlines() if n.strip() and not n.startswith("#"))
CODE_PACKAGES = ("dhc_env", "dhc_bench", "agents", "eval", "bench", "reports", "board", "train")
HYPERPARAMS = sorted(p.name for p in (REPO / "train" / "hyperparams").glob("*.yml"))
_IGNORE = shutil.ignore_patterns(
    ".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", ".ruff_cache", "results", "runs"
)


def _env() -> dict[str, str]:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", MPLBACKEND="Agg")
    env.pop("PYTHONPATH", None)
    return env


def _run(cmd: list[str], cwd: Path, timeout: float = 1800) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=_env())


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel, built from a copy of the source tree (the repository itself is left untouched)."""
    root = tmp_path_factory.mktemp("wheel")
    src = root / "src"
    shutil.copytree(REPO, src, ignore=_IGNORE)
    # a builder's own, untracked entry: never shipped
    (src / "leaderboard" / "entries" / "zz-local-untracked.json").write_text("{}\n")
    res = _run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(root / "dist"),
            ".",
        ],
        cwd=src,
    )
    assert res.returncode == 0, res.stderr
    (whl,) = (root / "dist").glob("dhc_bench-*.whl")
    return whl


@pytest.fixture(scope="module")
def venv(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv with the wheel installed (its dependencies seen from the test environment)."""
    root = tmp_path_factory.mktemp("venv") / "v"
    res = _run([sys.executable, "-m", "venv", "--without-pip", str(root)], cwd=root.parent)
    assert res.returncode == 0, res.stderr
    py = root / "bin" / "python"
    purelib = Path(
        _run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], root).stdout.strip()
    )
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (purelib / "_test_deps.pth").write_text("\n".join(sorted(deps)) + "\n")
    res = _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q", str(wheel)], cwd=root)
    assert res.returncode == 0, res.stderr
    return root


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    """A working directory whose generic names would shadow an unnamespaced install."""
    (tmp_path / "eval.py").write_text("raise SystemExit('the working directory eval.py was imported')\n")
    for name in ("agents", "train"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text(
            f"raise SystemExit('the working directory {name}/ was imported')\n"
        )
    return tmp_path


def test_wheel_claims_only_its_own_top_level_names(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        dist_info = next(n.split("/")[0] for n in names if n.split("/")[0].endswith(".dist-info"))
        top_level = z.read(f"{dist_info}/top_level.txt").decode().split()
    tops = {n.split("/")[0] for n in names} - {dist_info}
    assert tops == {"dhc_env", "dhc_bench"}
    assert sorted(top_level) == ["dhc_bench", "dhc_env"]


def test_wheel_version_has_one_owner(wheel: Path) -> None:
    import dhc_env

    assert wheel.name.split("-")[1] == dhc_env.__version__ == version("dhc-bench")


def test_wheel_ships_zoo_weights_hyperparameters_and_entries(wheel: Path) -> None:
    assert ZOO and ENTRIES and HYPERPARAMS
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        for agent in ZOO:
            for f in ("agent.json", "policy.safetensors"):
                path = f"dhc_bench/agents/zoo/{agent}/{f}"
                assert path in names, path
                assert z.read(path) == (REPO / "agents" / "zoo" / agent / f).read_bytes()
        for y in HYPERPARAMS:
            assert f"dhc_bench/train/hyperparams/{y}" in names
        for e in ENTRIES:
            assert f"dhc_bench/leaderboard/entries/{e}" in names
        assert not [n for n in names if n.startswith("dhc_bench/leaderboard/") and not n.endswith(".json")]
        shipped = sorted(n.split("/")[-1] for n in names if n.startswith("dhc_bench/leaderboard/entries/"))
        assert shipped == ENTRIES  # the listed ones only: the untracked local entry stays out


def test_the_list_of_shipped_entries_is_the_tracked_entries() -> None:
    if not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    res = _run(["git", "ls-files", "leaderboard/entries"], cwd=REPO)
    assert res.returncode == 0, res.stderr
    tracked = sorted(Path(line).name for line in res.stdout.split() if line.endswith(".json"))
    assert tracked == ENTRIES, "leaderboard/shipped.txt must list exactly the tracked entry files"
    on_disk = {p.name for p in (REPO / "leaderboard" / "entries").glob("*.json")}
    assert set(ENTRIES) <= on_disk


def test_every_code_package_ships_py_typed(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    for folder in CODE_PACKAGES:
        assert (REPO / folder / "py.typed").is_file(), folder
    installed = ["dhc_env", "dhc_bench", *(f"dhc_bench/{p}" for p in CODE_PACKAGES[2:])]
    assert [p for p in installed if f"{p}/py.typed" not in names] == []


def test_installed_cli_runs_the_demo_with_the_shipped_agents(venv: Path, workdir: Path) -> None:
    exe = venv / "bin" / "dhc-bench"
    py = venv / "bin" / "python"
    code = (
        "import json, dhc_bench, dhc_env\n"
        "from dhc_bench.agents.registry import ZOO_DIR, make_agent\n"
        "from dhc_bench.train.run import load_hyperparams\n"
        "import gymnasium as gym, numpy as np\n"
        "env = gym.make('DHC-Step-v0'); obs, _ = env.reset(seed=0)\n"
        "zoo = [p for p in sorted(ZOO_DIR.iterdir()) if (p / 'agent.json').is_file()]\n"
        "acts = {p.name: float(make_agent(str(p), env).predict(obs)[0][0]) for p in zoo}\n"
        "assert all(np.isfinite(list(acts.values())))\n"
        "print(json.dumps({'files': [dhc_bench.__file__, dhc_env.__file__, str(ZOO_DIR)], 'agents': sorted(acts),\n"
        "                  'lr': load_hyperparams('ppo', 'DHC-Tracking-v0')['model']['learning_rate']}))\n"
    )
    res = _run([str(py), "-c", code], cwd=workdir)
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    assert all(f.startswith(str(venv)) for f in info["files"]), info["files"]  # the wheel, not the repository
    assert info["agents"] == ZOO and info["lr"] > 0

    res = _run([str(exe), "demo", "--out", "out"], cwd=workdir)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and "rejected" not in res.stdout
    out = workdir / "out"
    assert (out / "tasks.png").stat().st_size > 0
    assert sorted(p.name for p in (out / "leaderboard" / "entries").iterdir()) == ENTRIES
    board = (out / "leaderboard" / "README.md").read_text()
    assert "PPO residual on PID-B" in board and "adaptive LuGre" in board

    res = _run([str(exe), "--version"], cwd=workdir)
    assert res.returncode == 0
    assert res.stdout.split() == ["dhc-bench", version("dhc-bench")]


def test_installed_cli_without_a_leaderboard_folder_says_so(venv: Path, tmp_path: Path) -> None:
    res = _run([str(venv / "bin" / "dhc-bench"), "leaderboard", "--no-plots"], cwd=tmp_path)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines() == [
        "dhc-bench leaderboard: error: --root leaderboard: no such leaderboard folder "
        "(create it, or give an existing folder with --root FOLDER)"
    ]
