"""The structure of the code, read from its source (ast), not from running it.

The import rule: dependencies point one way, solvers <- pinbal <- viz.

- ``pinbal.solvers`` (solvers/) is generic numerics: it imports nothing of pinbal but itself,
  neither Pinocchio nor ``pinbal.viz``;
- pinbal's domain (pinbal/) never imports ``pinbal.viz``, except ``pinbal/cli.py`` (its commands)
  and the figure step of ``pinbal reproduce``, ``pinbal.study.reproduce.figure_step``;
- ``pinbal.viz`` (viz/) reads pinbal's results and bodies;
- there is no import cycle among the modules, counting the imports inside functions too (so no
  lazy import hides one).

And no function over MAX_LINES lines in pinbal/, solvers/ or viz/.
"""
from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = {"pinbal": "pinbal", "solvers": "pinbal.solvers", "viz": "pinbal.viz"}  # folder: installed name
MAX_LINES = 60
# functions allowed over MAX_LINES, each with its reason (none today)
LONG_FUNCTIONS: dict[str, str] = {}
VIZ_IMPORTERS = {"pinbal.cli": None, "pinbal.study.reproduce": "figure_step"}  # module: the one function (None: any)


@dataclass(frozen=True)
class Import:
    importer: str  # module name
    imported: str  # module name
    function: str | None  # the enclosing function's name, None at module level


def module_name(path: Path) -> str:
    folder, *rest = path.relative_to(ROOT).with_suffix("").parts
    parts = [PACKAGES[folder], *rest]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def source_files() -> dict[str, Path]:
    return {module_name(path): path for folder in PACKAGES for path in sorted((ROOT / folder).rglob("*.py"))}


MODULES = source_files()


def imported_modules(node: ast.AST) -> list[str]:
    """The modules an import statement loads: ``from a import b`` loads a.b when that is a module."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    base = node.module or ""
    return [f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base for alias in node.names]


def imports_of(module: str) -> list[Import]:
    """Every import of ``module``'s source, with its enclosing function; ``if TYPE_CHECKING:`` left out."""
    found = []

    def visit(node: ast.AST, function: str | None) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and ast.unparse(child.test) == "TYPE_CHECKING":
                continue
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                found.extend(Import(module, name, function) for name in imported_modules(child))
            inner = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) and function is None else function
            visit(child, inner)

    visit(ast.parse(MODULES[module].read_text()), None)
    return found


ALL_IMPORTS = [i for module in MODULES for i in imports_of(module)]


def is_under(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def test_the_walk_sees_the_known_imports():
    """The walk itself: it finds imports at module level and inside functions, by module."""
    assert Import("pinbal.study.one_push", "pinbal.control.optimize", None) in ALL_IMPORTS
    assert Import("pinbal.study.reproduce", "pinbal.viz.figures", "figure_step") in ALL_IMPORTS
    assert Import("pinbal.solvers.boxddp", "pinbal.solvers.qp", None) in ALL_IMPORTS
    assert {"pinbal.solvers.boxddp", "pinbal.viz.figures", "pinbal.testing.chain_urdf"} <= set(MODULES)


def test_solvers_import_nothing_of_pinbal_pinocchio_or_viz():
    wrong = [i for i in ALL_IMPORTS if is_under(i.importer, "pinbal.solvers")
             and ((is_under(i.imported, "pinbal") and not is_under(i.imported, "pinbal.solvers"))
                  or is_under(i.imported, "pinocchio") or is_under(i.imported, "meshcat"))]
    assert not wrong


def test_pinbal_imports_viz_only_from_the_cli_and_the_figure_step():
    domain = [i for i in ALL_IMPORTS if not is_under(i.importer, "pinbal.viz") and is_under(i.imported, "pinbal.viz")]
    allowed = [i for i in domain if i.importer in VIZ_IMPORTERS and VIZ_IMPORTERS[i.importer] in (None, i.function)]
    assert domain == allowed
    assert [i.function for i in domain if i.importer == "pinbal.study.reproduce"] == ["figure_step"]


def test_no_import_cycle_even_through_imports_inside_functions():
    graph: dict[str, set[str]] = {module: set() for module in MODULES}
    for i in ALL_IMPORTS:
        if i.imported in MODULES and i.imported != i.importer:
            graph[i.importer].add(i.imported)
    state: dict[str, str] = {}

    def cycle_from(module: str, path: list[str]) -> list[str] | None:
        state[module] = "open"
        for target in sorted(graph[module]):
            if state.get(target) == "open":
                return path + [module, target]
            if target not in state and (found := cycle_from(target, path + [module])):
                return found
        state[module] = "done"
        return None

    cycles = [found for module in sorted(graph) if module not in state and (found := cycle_from(module, []))]
    assert not cycles


def long_functions() -> dict[str, int]:
    lengths = {}
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_LINES:
                    lengths[f"{module}.{node.name}"] = lines
    return lengths


def test_no_function_over_60_lines_but_the_listed_ones():
    assert set(long_functions()) <= set(LONG_FUNCTIONS)


def test_the_allow_list_of_long_functions_is_still_needed():
    """An entry whose function got short (or gone) is dropped from LONG_FUNCTIONS."""
    assert set(LONG_FUNCTIONS) <= set(long_functions())


def loaded_modules(statement: str) -> set[str]:
    code = f"import sys; {statement}; print(' '.join(sys.modules))"
    return set(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split())


@pytest.mark.parametrize("statement", ["import pinbal", "import pinbal.cli", "import pinbal.files"])
def test_light_modules_do_not_import_pinocchio(statement):
    assert not {"pinocchio", "numba", "meshcat", "matplotlib"} & loaded_modules(statement)


def test_import_pinbal_loads_no_numpy_and_its_api_resolves():
    assert "numpy" not in loaded_modules("import pinbal")
    import pinbal

    for name in pinbal.__all__:
        assert getattr(pinbal, name) is not None, name
    assert pinbal.load_body.__module__ == "pinbal.model.body" and pinbal.simulate.__name__ == "pinbal.control.simulate"
    with pytest.raises(AttributeError):
        pinbal.no_such_name  # noqa: B018


def test_the_lazy_commands_help_lines_are_the_commands_own():
    """``pinbal --help`` lists the lazy commands without importing them: their lines must be theirs."""
    import importlib

    from pinbal.cli import LAZY_COMMANDS

    for module, command, line in LAZY_COMMANDS.values():
        assert getattr(importlib.import_module(module), command).get_short_help_str(limit=200) == line
    listing = subprocess.run([sys.executable, "-m", "pinbal.cli", "--help"], capture_output=True, text=True, check=True)
    assert all(name in listing.stdout for name in LAZY_COMMANDS)


LAYERS = {  # a package: the packages it may not import (pinbal/'s own modules: any of them)
    "pinbal.model": ("pinbal.control", "pinbal.study", "pinbal.viz"),
    "pinbal.control": ("pinbal.study", "pinbal.viz"),
    "pinbal.study": (),
}
SHARED = ("pinbal.engine", "pinbal.errors", "pinbal.files", "pinbal.live_line", "pinbal.push_shape", "pinbal.settings")


def test_the_concepts_are_layered():
    """pinbal's modules by concept: the shared ones (pinbal/*.py but the CLI) import no concept,
    the model no controller or study, the controllers no study."""
    wrong = [i for i in ALL_IMPORTS for package, banned in LAYERS.items()
             if is_under(i.importer, package) and any(is_under(i.imported, b) for b in banned)]
    wrong += [i for i in ALL_IMPORTS if i.importer in SHARED and any(is_under(i.imported, p) for p in LAYERS)]
    assert not wrong
    top = {m for m in MODULES if m.count(".") == 1 and m.startswith("pinbal.")}
    assert top == {*SHARED, "pinbal.cli", *LAYERS, "pinbal.solvers", "pinbal.viz", "pinbal.testing"}
