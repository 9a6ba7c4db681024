"""Imports run one way: data -> core models -> studies -> cli.

Every module under ``src/gridminer`` is parsed with :mod:`ast` (nothing is imported) and every
``import gridminer.x`` / ``from gridminer.x import ...`` in it -- at module level or inside a
function -- is checked against the layer table below. The one allowed exception is a deprecated
alias: a module-level ``__getattr__`` that warns ``DeprecationWarning`` may import the new home of
a name that moved up the layers, because it runs only when someone asks for the old name.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "gridminer"

# Layer of each top-level part of the package (lower number = lower layer). A module may import
# its own layer and the ones below; studies and cli are above every computation.
LAYERS = {
    "_validation": 0,  # argument checks shared by every layer; imports nothing of gridminer
    "_deprecation": 0,  # deprecated aliases (old names); imports nothing of gridminer
    "data": 1,
    "config": 2,
    "mining": 2,
    "participation": 2,
    "products": 2,
    "clearing": 2,
    "events": 2,
    "dispatch": 2,
    "reference": 2,
    "site": 3,
    "casestudy": 3,
    "dynamics": 3,
    "studies": 3,
    "examples": 3,
    "cli": 4,
    "__main__": 4,
}
# Pairs that are forbidden although the layer numbers alone would allow them.
FORBIDDEN = {("site", "casestudy"): "site never imports casestudy (casestudy's report may import site)"}


def _part(module: str) -> str:
    """``gridminer.dispatch.engine`` -> ``dispatch``; ``gridminer`` -> ``""``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_part(name: str) -> bool:
    return (SRC / name).is_dir() or (SRC / f"{name}.py").is_file()


def _is_deprecated_alias(fn: ast.AST) -> bool:
    return (isinstance(fn, ast.FunctionDef) and fn.name == "__getattr__"
            and any(isinstance(n, ast.Name) and n.id == "DeprecationWarning" for n in ast.walk(fn)))


def _imports(path: Path):
    """(line, imported module) for every gridminer import outside a deprecated alias."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = _module_name(path) if path.name == "__init__.py" else _module_name(path).rpartition(".")[0]
    skip = {id(n) for fn in tree.body if _is_deprecated_alias(fn) for n in ast.walk(fn)}
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # ``from gridminer import dispatch`` imports the submodule gridminer.dispatch
            # (``from gridminer import __version__`` imports the top-level package only)
            if mod == "gridminer":
                names = [f"{mod}.{a.name}" if _is_part(a.name) else mod for a in node.names]
            else:
                names = [mod]
        else:
            continue
        for name in names:
            if name == "gridminer" or name.startswith("gridminer."):
                yield node.lineno, name


MODULES = sorted(p for p in SRC.rglob("*.py"))


def test_every_part_of_the_package_has_a_layer():
    parts = {_part(_module_name(p)) for p in MODULES} - {""}
    missing = sorted(parts - set(LAYERS))
    assert not missing, f"add these to LAYERS in {Path(__file__).name}: {missing}"


def test_data_imports_nothing_above_it():
    """The store and the readers are the bottom layer: no module under gridminer/data imports
    any other part of gridminer (the shared argument checks aside)."""
    bad = []
    for path in SRC.joinpath("data").rglob("*.py"):
        for line, name in _imports(path):
            if LAYERS.get(_part(name), 99) > LAYERS["data"]:
                bad.append(f"{path.relative_to(SRC.parent)}:{line} imports {name}")
    assert not bad, "gridminer.data must not import upward:\n" + "\n".join(bad)


@pytest.mark.parametrize("name", [k for k, v in LAYERS.items() if v == 0])
def test_base_helpers_import_nothing_of_gridminer(name):
    assert list(_imports(SRC / f"{name}.py")) == []


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(SRC)))
def test_imports_run_down_the_layers(path):
    here = _part(_module_name(path))
    if here == "" or here not in LAYERS:  # the top-level namespace is lazy; unknown parts fail above
        return
    bad = []
    for line, name in _imports(path):
        there = _part(name)
        if there == "" or there == here:
            continue
        if there not in LAYERS:
            bad.append(f"line {line}: {name} is in no layer")
        elif LAYERS[there] > LAYERS[here]:
            bad.append(f"line {line}: {here} (layer {LAYERS[here]}) imports {name} (layer {LAYERS[there]})")
        elif (here, there) in FORBIDDEN:
            bad.append(f"line {line}: {FORBIDDEN[here, there]} ({name})")
    assert not bad, f"{path.relative_to(SRC.parent)}:\n" + "\n".join(bad)


def test_the_checker_sees_upward_imports(tmp_path):
    """The parser catches every spelling of an upward import, and lets only a deprecated
    alias through (so the tests above can fail)."""
    pkg = tmp_path / "gridminer" / "data"
    pkg.mkdir(parents=True)
    f = pkg / "x.py"
    for part in ("dispatch", "cli"):
        (tmp_path / "gridminer" / part).mkdir()
    f.write_text(
        "import gridminer.mining\n"
        "from gridminer import __version__\n"
        "from gridminer import dispatch\n"
        "def g():\n    from gridminer.dynamics.case import sfr_parameters\n"
        "from . import store\n"
        "from .. import cli\n"
        "def __getattr__(name):\n"
        "    import warnings\n"
        "    warnings.warn('moved', DeprecationWarning)\n"
        "    from gridminer.casestudy import report\n",
        encoding="utf-8",
    )
    global SRC
    old, SRC = SRC, tmp_path / "gridminer"
    try:
        found = [name for _, name in _imports(f)]
    finally:
        SRC = old
    assert sorted(found) == ["gridminer", "gridminer.cli", "gridminer.data", "gridminer.dispatch",
                             "gridminer.dynamics.case", "gridminer.mining"]


# Where the zone name may still be spelled out (not yet through MARKET_TZ): nowhere else.
_ZONE_LITERAL_ALLOWED = {"data/timestamps.py"}


def test_market_zone_is_one_constant():
    """The zone ``"America/Chicago"`` as a value appears once, as
    :data:`gridminer.data.timestamps.MARKET_TZ`; everything else uses the constant (messages
    may name the zone in their text)."""
    bad = []
    for path in MODULES:
        rel = str(path.relative_to(SRC))
        if rel in _ZONE_LITERAL_ALLOWED:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                      if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))
                      and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and node.value == "America/Chicago" and id(node) not in docstrings:
                bad.append(f"{rel}:{node.lineno}")
    assert not bad, "spell the zone as gridminer.data.timestamps.MARKET_TZ: " + ", ".join(bad)
