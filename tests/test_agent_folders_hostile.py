"""Hostile agent folders: each case is one line of error naming the folder and the field, never a traceback.

Built like the fuzz set (``bench/fuzz_cases.py``): a table of cases, each a way to spoil a copy of a
zoo agent, with what the one-line error must name. Loading never runs code, never reads a file
the agent does not name, and never hangs on a FIFO or a huge sparse file.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from dhc_bench.agents.loading import AGENT_JSON, load_actor, read_agent_json
from dhc_bench.agents.registry import agent_card, files_hash

REPO = Path(__file__).resolve().parent.parent
SOURCE = REPO / "agents" / "zoo" / "ppo_pid_s0"


def _meta(folder: Path) -> dict:
    return json.loads((folder / AGENT_JSON).read_text())


def _edit(change: Callable[[dict], None]) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        meta = _meta(folder)
        change(meta)
        (folder / AGENT_JSON).write_text(json.dumps(meta))

    return apply


def _text(text: str | bytes) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        (folder / AGENT_JSON).write_bytes(text if isinstance(text, bytes) else text.encode())

    return apply


def _raw_edit(old: str, new: str) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        text = json.dumps(_meta(folder))
        assert old in text
        (folder / AGENT_JSON).write_text(text.replace(old, new, 1))

    return apply


def _deep_inside(folder: Path) -> None:
    meta = _meta(folder)
    text = json.dumps(meta)
    (folder / AGENT_JSON).write_text(text[:-1] + ', "training2": ' + "[" * 5000 + "]" * 5000 + "}")


def _sparse(name: str, size: int) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        with open(folder / name, "wb") as fh:
            fh.truncate(size)

    return apply


def _fifo(name: str) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        (folder / name).unlink(missing_ok=True)
        os.mkfifo(folder / name)

    return apply


def _symlink_agent_json(target: str) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        (folder / AGENT_JSON).unlink()
        (folder / AGENT_JSON).symlink_to(target)

    return apply


#: (case, spoil the folder, what the one-line error must contain)
CASES: list[tuple[str, Callable[[Path], None], str]] = [
    ("deep_nesting_one_line", _text("[" * 200_000), "nested more than the limit"),
    ("deep_nesting_objects", _text('{"a":' * 50_000 + "1" + "}" * 50_000), "nested more than the limit"),
    ("deep_nesting_inside_a_valid_document", _deep_inside, "nested more than the limit"),
    ("agent_json_over_the_size_cap_sparse", _sparse(AGENT_JSON, 1 << 30), "larger than the limit"),
    ("not_utf8", _text(b"\xff\xfe{}"), "not valid JSON"),
    ("not_json", _text("{format: 1}"), "not valid JSON"),
    ("a_list_not_an_object", _text("[]"), "the document must be"),
    ("nan_scale", _raw_edit('"scale": ', '"scale": NaN, "x_scale": '), "field 'residual.scale'"),
    ("infinite_timesteps", _raw_edit('"timesteps": ', '"timesteps": Infinity, "x": '), "field 'training.timesteps'"),
    ("class_field_top_level", _edit(lambda m: m.update({"class": "os.system"})), "field 'class' is not allowed"),
    ("module_field_top_level", _edit(lambda m: m.update({"module": "subprocess"})), "field 'module' is not allowed"),
    ("class_in_training", _edit(lambda m: m["training"].update({"__class__": "x"})), "field 'training.__class__'"),
    (
        "module_in_architecture",
        _edit(lambda m: m["architecture"].update({"module": "torch.nn"})),
        "architecture.module",
    ),
    ("py_object_in_residual", _edit(lambda m: m["residual"].update({"py/object": "os.system"})), "residual.py/object"),
    ("unknown_key_in_weights", _edit(lambda m: m["weights"].update({"loader": "pickle"})), "field 'weights.loader'"),
    (
        "unknown_deployment_key",
        _edit(lambda m: m.update({"deployment": {"authority": 0.5, "trained_scale": 0.5, "hook": "x"}})),
        "deployment.hook",
    ),
    (
        "nested_env_kwargs",
        _edit(lambda m: m["training"].update({"env_kwargs": {"f": {"g": 1}}})),
        "training.env_kwargs",
    ),
    ("training_not_an_object", _edit(lambda m: m.update({"training": [1, 2]})), "field 'training'"),
    ("control_characters_in_a_key", _edit(lambda m: m["training"].update({"a\nb\rc": 1})), "training.a\\nb\\rc"),
    (
        "weights_file_escapes_the_folder",
        _edit(lambda m: m["weights"].update({"file": "../x.safetensors"})),
        "field 'weights.file'",
    ),
    ("weights_sha_forged", _edit(lambda m: m["weights"].update({"sha256": "0" * 64})), "field 'weights.sha256'"),
    ("weights_file_is_a_fifo", _fifo("policy.safetensors"), "field 'weights.file'"),
    ("agent_json_is_a_fifo", _fifo(AGENT_JSON), "no agent.json in"),
    ("agent_json_links_to_dev_zero", _symlink_agent_json("/dev/zero"), "no agent.json in"),
    (
        "huge_layer",
        _edit(lambda m: m["architecture"].update({"layer_sizes": [5, 60000, 1]})),
        "architecture.layer_sizes[1]",
    ),
    ("evaluations_csv_sparse_20_gb", _sparse("evaluations.csv", 20 << 30), "evaluations.csv has"),
    ("evaluations_csv_is_a_fifo", _fifo("evaluations.csv"), "evaluations.csv is not a regular file"),
]


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    dst = tmp_path / "agent [copy]"
    shutil.copytree(SOURCE, dst)
    return dst


def load_error(folder: Path) -> str | None:
    """The error of building the agent's card (load + hash), or ``None`` if it loads."""
    try:
        agent_card(str(folder))
    except ValueError as exc:
        return str(exc)
    return None


@pytest.mark.parametrize(("case", "spoil", "needle"), CASES, ids=[c[0] for c in CASES])
def test_hostile_agent_folder_is_one_line_naming_folder_and_field(folder, case, spoil, needle) -> None:
    spoil(folder)
    msg = load_error(folder)
    assert msg is not None, f"{case}: accepted"
    assert "\n" not in msg and "Traceback" not in msg
    assert needle in msg, msg
    assert str(folder) in msg, msg


def test_stray_files_are_ignored_unread(folder: Path) -> None:
    clean = files_hash(folder)
    with open(folder / "junk.bin", "wb") as fh:  # a 20 GB sparse file: hashing it would take minutes
        fh.truncate(20 << 30)
    os.mkfifo(folder / "pipe")
    (folder / "sub").mkdir()
    (folder / "sub" / "x.py").write_text("raise SystemExit('read')\n")
    card = agent_card(str(folder))
    assert card["model_hash"] == clean == files_hash(SOURCE)
    load_actor(folder)
    assert read_agent_json(folder)["weights"]["file"] == "policy.safetensors"


def test_the_shipped_zoo_still_loads_with_its_hashes() -> None:
    for p in sorted((REPO / "agents" / "zoo").iterdir()):
        if (p / AGENT_JSON).is_file():
            read_agent_json(p)
