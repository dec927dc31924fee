"""Package data of the wheel; the shipped leaderboard entries are those listed in ``leaderboard/shipped.txt``.

Everything else is configured in ``pyproject.toml``. A glob (``entries/*.json``) would also pack an
untracked local entry of the builder's checkout; the list is the repository's record of the shipped
entries, and ``tests/test_packaging.py`` checks that it names exactly the tracked entry files.
"""

from pathlib import Path

from setuptools import setup

_LIST = Path(__file__).resolve().parent / "leaderboard" / "shipped.txt"
_SHIPPED = [n.strip() for n in _LIST.read_text().splitlines() if n.strip() and not n.startswith("#")]

setup(
    package_data={
        "*": ["py.typed", "*.yml", "*.yaml", "*.json", "*.npz"],
        "dhc_bench.agents": ["zoo/*/agent.json", "zoo/*/*.safetensors", "zoo/*/evaluations.csv"],
        "dhc_bench.train.hyperparams": ["*.yml"],
        "dhc_bench.leaderboard": [f"entries/{n}" for n in _SHIPPED],
    }
)
