"""Every public function or method that takes arguments documents them in a numpydoc ``Parameters`` section.

The files of every package (``dhc_env``, ``agents``, ``eval``, ``board``, ``train``, ``reports``,
``bench``, ``dhc_bench``) are read with :mod:`ast`, nothing imported. A function counts as public when
its name and the names of the classes around it have no leading underscore; it is checked when it
takes an argument other than ``self``/``cls`` (positional, keyword-only, ``*args`` or ``**kwargs``).
Not checked, as numpydoc has it:

- functions nested in functions (not part of any API), and ``_private``/``__dunder__`` names (a
  class's ``__init__`` arguments belong in the class docstring);
- property getters, setters and deleters (the property's docstring describes the attribute);
- ``@typing.overload`` stubs (the implementation carries the docstring);
- methods that only implement an inherited interface documented on the parent
  (:data:`INTERFACE_METHODS`), and only when their docstring names that interface.

A ``Parameters`` section must name exactly the function's arguments (each described, none that
is gone).
"""

from __future__ import annotations

import ast
import re
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / ".ci"))
from package_tree import package_dirs  # noqa: E402

#: The folders walked (with their subfolders), one per top package of pyproject.toml.
PACKAGES = ("dhc_env", "agents", "eval", "board", "train", "reports", "bench", "dhc_bench")

#: Methods that implement an interface documented on the parent class, which numpydoc lets a
#: subclass leave to the parent. Each maps to the names of the interface methods it may implement;
#: the method's docstring must name one of them (so that a reader knows where its arguments are
#: described), else it needs its own ``Parameters`` section.
INTERFACE_METHODS: dict[str, tuple[str, ...]] = {
    # gymnasium: ``Env.reset(*, seed, options)``, ``Env.step(action)`` and ``VectorEnv.reset``/``step``
    # have their arguments documented on gymnasium's classes; ours change none of their meanings.
    "reset": ("gymnasium.Env.reset", "gymnasium.vector.VectorEnv.reset", "gymnasium.Wrapper.reset"),
    "step": ("gymnasium.Env.step", "gymnasium.vector.VectorEnv.step", "gymnasium.Wrapper.step"),
    # gymnasium's ``VectorEnv.close_extras(**kwargs)`` hook, called by ``close``
    "close_extras": ("gymnasium.vector.VectorEnv.close_extras",),
    # Stable-Baselines3's abstract ``VecEnv`` methods, documented on ``VecEnv`` (and ``VecEnvWrapper``)
    "step_async": ("VecEnv.step_async",),
    "get_attr": ("VecEnv.get_attr",),
    "set_attr": ("VecEnv.set_attr",),
    "env_method": ("VecEnv.env_method",),
    "env_is_wrapped": ("VecEnv.env_is_wrapped",),
}

_SECTION = re.compile(r"^Parameters\n-{3,}$", flags=re.M)
_NEXT_SECTION = re.compile(r"^\S.*\n-{3,}$", flags=re.M)
#: A parameter's line in the section: ``name : type``, ``x, y : type``, ``**changes : Any`` or a bare name.
_PARAM_LINE = re.compile(r"^(\*{0,2}[A-Za-z_][\w, *]*?)\s*(?::|$)")
_EXEMPT_DECORATORS = {"property", "setter", "getter", "deleter", "overload", "cached_property"}

_Func = ast.FunctionDef | ast.AsyncFunctionDef


def _decorator_names(fn: _Func) -> set[str]:
    names = set()
    for d in fn.decorator_list:
        d = d.func if isinstance(d, ast.Call) else d
        if isinstance(d, ast.Attribute):
            names.add(d.attr)  # functools.cached_property, typing.overload, x.setter
        elif isinstance(d, ast.Name):
            names.add(d.id)
    return names


def _arguments(fn: _Func, in_class: bool) -> list[str]:
    a = fn.args
    names = [x.arg for x in a.posonlyargs + a.args]
    if in_class and "staticmethod" not in _decorator_names(fn) and names and names[0] in ("self", "cls"):
        names = names[1:]
    names += [x.arg for x in a.kwonlyargs]
    names += [x.arg for x in (a.vararg, a.kwarg) if x is not None]
    return names


def _public_functions(body: list[ast.stmt], prefix: str = "", in_class: bool = False) -> Iterator[tuple[str, _Func]]:
    """``(qualified name, node)`` of the public functions and methods of a module body, in order."""
    for node in body:
        if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            yield from _public_functions(node.body, f"{prefix}{node.name}.", in_class=True)
        elif isinstance(node, _Func) and not node.name.startswith("_"):
            yield prefix + node.name, node
        elif isinstance(node, ast.If | ast.Try):  # definitions under a version or import guard
            blocks = [node.body, node.orelse] + ([node.finalbody] if isinstance(node, ast.Try) else [])
            blocks += [h.body for h in getattr(node, "handlers", [])]
            for block in blocks:
                yield from _public_functions(block, prefix, in_class)


def _files() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def _documented_names(doc: str) -> set[str] | None:
    """The names the ``Parameters`` section of ``doc`` describes (stars dropped), or None without one."""
    m = _SECTION.search(doc)
    if m is None:
        return None
    body = doc[m.end() :]
    end = _NEXT_SECTION.search(body)
    names = set()
    for line in (body[: end.start()] if end else body).splitlines():
        if line[:1].strip() and (p := _PARAM_LINE.match(line)):
            names.update(n.strip().lstrip("*") for n in p.group(1).split(","))
    return names


def _interface_of(name: str, doc: str) -> str | None:
    """The interface named in ``doc`` that exempts method ``name``, or None."""
    return next((ref for ref in INTERFACE_METHODS.get(name, ()) if ref in doc), None)


def _scan() -> tuple[list[str], dict[str, str]]:
    """The undocumented functions (``file:qualname``), and the interface methods excused (with their interface)."""
    missing, excused = [], {}
    for path in _files():
        rel = path.relative_to(ROOT).as_posix()
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=rel)
        for qualname, fn in _public_functions(tree.body):
            in_class = "." in qualname
            if not _arguments(fn, in_class) or _decorator_names(fn) & _EXEMPT_DECORATORS:
                continue
            doc = ast.get_docstring(fn) or ""
            if _SECTION.search(doc):
                continue
            key = f"{rel}:{qualname}"
            interface = _interface_of(fn.name, doc) if in_class else None
            if interface is not None:
                excused[key] = interface
            else:
                missing.append(key)
    return missing, excused


MISSING, EXCUSED = _scan()


def test_the_walk_covers_every_package():
    # a package of pyproject.toml outside PACKAGES would escape the check
    walked = [ROOT / p for p in PACKAGES]
    for pkg, folder in package_dirs().items():
        if any(folder.glob("*.py")):
            assert any(folder == w or w in folder.parents for w in walked), f"{pkg} ({folder}) is not walked"
    # and the walk finds what it should: a documented function, an interface method, a private one
    names = {
        f"{p.relative_to(ROOT).as_posix()}:{q}"
        for p in _files()
        for q, _ in _public_functions(ast.parse(p.read_bytes()).body)
    }
    assert "dhc_env/vector.py:DHCVectorEnv.reset_rows" in names
    assert "dhc_env/sb3.py:SB3VecEnv.step_async" in names
    assert not any(":_" in n or "._" in n for n in names)


def test_section_detection():
    doc = ast.get_docstring(
        ast.parse('def f(x):\n    """Do.\n\n    Parameters\n    ----------\n    x : int\n    """').body[0]
    )
    assert _SECTION.search(doc or "")
    assert not _SECTION.search("Do.\n\nReturns\n-------\nint\n    The parameters.")
    section = "Do.\n\nParameters\n----------\nx, y : float\n    Two.\n**kw : Any\n    More: see\nz\n"
    section += "\nReturns\n-------\nw : int\n"
    assert _documented_names(section) == {"x", "y", "kw", "z"}
    fn = ast.parse("class A:\n    @staticmethod\n    def f(self, /, a, *b, c, **d): ...").body[0].body[0]
    assert _arguments(fn, in_class=True) == ["self", "a", "c", "b", "d"]


def test_every_public_function_with_arguments_has_a_parameters_section():
    assert not MISSING, (
        f"{len(MISSING)} public functions with arguments have no numpydoc 'Parameters' section "
        "(or, for an inherited interface method, a docstring naming the interface it implements):\n  "
        + "\n  ".join(MISSING)
    )


def test_parameters_sections_name_exactly_the_arguments():
    # a section that skips an argument, or describes one the function no longer has, is wrong too
    wrong = []
    for path in _files():
        rel = path.relative_to(ROOT).as_posix()
        for qualname, fn in _public_functions(ast.parse(path.read_text(encoding="utf-8")).body):
            names = _documented_names(ast.get_docstring(fn) or "")
            if names is None:
                continue
            args = set(_arguments(fn, "." in qualname))
            if names != args:
                missing, extra = sorted(args - names), sorted(names - args)
                wrong.append(f"{rel}:{qualname}: undocumented {missing}, not arguments {extra}")
    assert not wrong, "Parameters sections that do not match the signature:\n  " + "\n  ".join(wrong)


def test_interface_methods_name_their_interface():
    # each entry names interface methods of its own name (``reset`` cannot be excused by ``Env.step``)
    for name, refs in INTERFACE_METHODS.items():
        assert refs and all(ref.endswith("." + name) for ref in refs), name
    # and the allow-list stays as small as its use: an entry no method needs must go
    used = {key.rsplit(".", 1)[1] for key in EXCUSED}
    assert set(INTERFACE_METHODS) == used, f"unused INTERFACE_METHODS entries: {set(INTERFACE_METHODS) - used}"
