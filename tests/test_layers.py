"""The package's layers: every module imports, and none imports from a layer above its own.

The order is the one of `mjheli/__init__.py`'s docstring and the README's table of layers; a
module may import from its own layer and from any layer before it in `LAYERS`.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import mjheli

PACKAGE = Path(mjheli.__file__).parent
LAYERS = ("errors", "physics", "plants", "conditions", "control", "flights", "recording", "campaigns", "envs", "cli", "__init__",
          "__main__")
TOP_LEVEL_MODULES = {"__init__", "__main__", "cli", "errors"}


def module_names() -> list[str]:
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        names.append(".".join(("mjheli", *parts)))
    return names


def layer_of(module: str) -> str:
    """'mjheli.physics.rotor' -> 'physics'; 'mjheli.cli' -> 'cli'; 'mjheli' -> '__init__'."""
    parts = module.split(".")
    if len(parts) == 1:
        return "__init__"
    if parts[1] not in LAYERS:
        raise AssertionError(f"{module} is in no layer: add it to a subpackage, or its layer to LAYERS")
    return parts[1]


def imported_modules(path: Path, module: str) -> set[str]:
    """The mjheli modules that `path` imports, anywhere in it (also inside functions)."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.split(".")[0] == "mjheli")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            if target.split(".")[0] != "mjheli":
                continue
            found.add(target)
            # `from mjheli.plants import native` imports the module mjheli.plants.native
            for alias in node.names:
                if PACKAGE.parent.joinpath(*target.split("."), f"{alias.name}.py").exists():
                    found.add(f"{target}.{alias.name}")
    return found


def upward_imports(path: Path, module: str) -> list[str]:
    own = LAYERS.index(layer_of(module))
    return sorted(target for target in imported_modules(path, module) if target != "mjheli" and LAYERS.index(layer_of(target)) > own)


@pytest.mark.parametrize("module", module_names())
def test_every_module_imports(module):
    importlib.import_module(module)


@pytest.mark.parametrize("module", module_names())
def test_no_module_imports_from_a_layer_above(module):
    path = PACKAGE.joinpath(*module.split(".")[1:])
    path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
    assert upward_imports(path, module) == []


def test_the_top_level_holds_only_the_command_the_errors_and_the_package():
    assert {path.stem for path in PACKAGE.glob("*.py")} <= TOP_LEVEL_MODULES
    layers = {path.name for path in PACKAGE.iterdir() if (path / "__init__.py").is_file()}
    assert layers == set(LAYERS) - TOP_LEVEL_MODULES


def test_each_layer_says_what_it_is_and_what_it_may_import():
    for layer in set(LAYERS) - TOP_LEVEL_MODULES:
        docstring = ast.get_docstring(ast.parse((PACKAGE / layer / "__init__.py").read_text()))
        assert docstring and "import" in docstring.lower(), layer


def test_the_check_catches_an_upward_import(tmp_path):
    """The same check on a physics module that imports a flight loop, and on a relative import."""
    absolute = tmp_path / "rotor.py"
    absolute.write_text("from mjheli.flights.flight import fly\n")
    assert upward_imports(absolute, "mjheli.physics.rotor") == ["mjheli.flights.flight"]
    relative = tmp_path / "trim.py"
    relative.write_text("def late():\n    from ..campaigns import campaign\n")
    assert upward_imports(relative, "mjheli.control.trim") == ["mjheli.campaigns", "mjheli.campaigns.campaign"]
    downward = tmp_path / "mission.py"
    downward.write_text("from mjheli.physics.state import N_STATES\nfrom mjheli.errors import InputError\n")
    assert upward_imports(downward, "mjheli.flights.mission") == []
