"""The import contract (issue 26): imports run one way, down, and form no cycle.

Read from the source with ``ast`` (nothing is imported): every ``import`` of a goniorig module,
at module level or inside a function (an import deferred into a function is still a dependency),
except those under ``if TYPE_CHECKING:`` (types only). The repository's folders are mapped as
pyproject maps them: ``rig/`` is ``goniorig``, ``drivers/`` ``goniorig.drivers``, ``sim/``
``goniorig.sim``.

The layers, bottom up: the drivers (they know nothing of the rest); the simulator (sim: it may use
the drivers' codecs and the one shared geometry, :mod:`goniorig.geometry`); the controller, the
photometry and the outputs; the library (:mod:`goniorig.api`); the command (:mod:`goniorig.cli`).
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {"rig": "goniorig", "drivers": "goniorig.drivers", "sim": "goniorig.sim"}
#: modules below everything else that the simulator shares with the controller (pure functions)
SHARED = {"goniorig.geometry"}
#: the composition of the simulated rig: the controller's only modules that import the simulator
SIM_COMPOSITION = {"goniorig.scanning.simrig", "goniorig.scanning.luminaire_spec"}
#: the command line: nothing but the command imports these
COMMAND = {"goniorig.cli", "goniorig.present", "goniorig.helptext"}
#: outputs that receive their data: they import neither the library, the store nor the scan
RECEIVERS = (
    "goniorig.outputs.report",
    "goniorig.outputs.report_tables",
    "goniorig.outputs.report_design",
    "goniorig.outputs.report_pdf",
    "goniorig.outputs.report_print",
    "goniorig.outputs.document",
    "goniorig.outputs.exports",
    "goniorig.outputs.diagrams",
    "goniorig.outputs.formats",
    "goniorig.design.figures",
)


def _modules() -> dict[str, Path]:
    out = {}
    for folder, package in FOLDERS.items():
        for f in (ROOT / folder).rglob("*.py"):
            parts = [p for p in f.relative_to(ROOT / folder).with_suffix("").parts if p != "__init__"]
            out[".".join([package, *parts])] = f
    return out


MODULES = _modules()


def _owner(name: str) -> str | None:
    """The module an imported name belongs to (a name imported from a package: the package)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(path: Path) -> set[str]:
    found: set[str] = set()

    def visit(node: ast.AST, types_only: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                visit(child, True)
                continue
            if isinstance(child, (ast.Import, ast.ImportFrom)) and not types_only:
                if isinstance(child, ast.Import):
                    names = [a.name for a in child.names]
                else:
                    names = [child.module or ""] + [f"{child.module}.{a.name}" for a in child.names]
                found.update(o for o in map(_owner, names) if o)
            visit(child, types_only)

    visit(ast.parse(path.read_text()), False)
    return found


@functools.cache
def graph() -> dict[str, set[str]]:
    """Each module's imports of the package's modules (parsed once per worker, when first asked: at
    collection every xdist worker paid for it)."""
    return {m: _imports(f) - {m, "goniorig"} for m, f in MODULES.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def _in(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def test_the_graph_is_read_from_every_module():
    assert {"goniorig.api", "goniorig.drivers.t10a", "goniorig.sim.world", "goniorig.outputs.formats.ies"} <= set(
        MODULES
    )
    assert "goniorig.store" in graph()["goniorig.api"] and "goniorig.drivers.base" in graph()["goniorig.drivers.t10a"]


def test_no_module_imports_itself_back():
    assert _cycles(graph()) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_the_drivers_know_nothing_of_the_rest():
    for m, deps in graph().items():
        if _in(m, "goniorig.drivers"):
            assert all(_in(d, "goniorig.drivers") for d in deps), (m, deps)


def test_the_simulator_uses_only_the_drivers_and_the_shared_geometry():
    for m, deps in graph().items():
        if _in(m, "goniorig.sim"):
            assert all(_in(d, "goniorig.sim") or _in(d, "goniorig.drivers") or d in SHARED for d in deps), (m, deps)


def test_only_the_simulated_rigs_composition_imports_the_simulator():
    for m, deps in graph().items():
        if not (_in(m, "goniorig.sim") or _in(m, "goniorig.drivers")) and m not in SIM_COMPOSITION:
            assert not any(_in(d, "goniorig.sim") for d in deps), (m, deps)


def test_only_the_command_imports_the_command_and_only_it_and_the_package_the_library():
    for m, deps in graph().items():
        if m not in COMMAND and m != "goniorig.__main__":
            assert not deps & COMMAND, (m, deps & COMMAND)
        if m not in COMMAND and m != "goniorig":
            assert "goniorig.api" not in deps, m


def test_the_outputs_receive_their_data():
    below = {"goniorig.api", "goniorig.store", "goniorig.scanning.runner", "goniorig.scanning.engine"}
    for m, deps in graph().items():
        if any(_in(m, r) for r in RECEIVERS):
            assert not deps & below, (m, deps & below)


def test_the_report_imports_neither_the_api_nor_the_store_not_even_for_its_types():
    """Issue 26: the report is built from data handed over; its modules name no API or store type."""
    for m in (
        "goniorig.outputs.report",
        "goniorig.outputs.report_tables",
        "goniorig.outputs.report_design",
        "goniorig.outputs.report_pdf",
    ):
        text = MODULES[m].read_text()
        assert "goniorig.api" not in text and "goniorig.store" not in text, m


def test_a_module_over_600_lines_says_why_in_its_docstring():
    """Issue 26: no module over 600 lines without a reason ("Size (over 600 lines): …")."""
    for m, f in MODULES.items():
        text = f.read_text()
        if text.count("\n") > 600:
            doc = ast.get_docstring(ast.parse(text)) or ""
            assert "Size (over 600 lines):" in doc, m


def test_an_import_inside_a_function_says_what_it_defers():
    """Issue 26: an import is deferred into a function only to keep a heavy library out of its
    module's import, and says so: "# deferred: would load numpy, scipy" (or a reason in its own
    words, "(deferred: …)", "(here: …)")."""
    for m, f in MODULES.items():
        lines = f.read_text().split("\n")

        def visit(node: ast.AST, in_function: bool, types_only: bool, module: str = m, lines: list = lines) -> None:
            for child in ast.iter_child_nodes(node):
                tc = isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test)
                if in_function and not (types_only or tc) and isinstance(child, (ast.Import, ast.ImportFrom)):
                    text = "\n".join(lines[child.lineno - 1 : child.end_lineno])
                    assert "deferred" in text or "(here:" in text, (module, child.lineno, text)
                inside = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
                visit(child, inside, types_only or tc)

        visit(ast.parse("\n".join(lines)), False, False)


def test_the_analysis_and_the_photometry_read_records_not_the_store():
    """Issue 26: the analysis works on the records it is handed (goniorig.records), and the
    photometry and design on distributions: none of them imports the store."""
    for m, deps in graph().items():
        if any(_in(m, p) for p in ("goniorig.analysis", "goniorig.photometry", "goniorig.design")):
            assert not any(_in(d, "goniorig.store") for d in deps), (m, deps)


def test_no_module_imports_scipy_stats():
    """Importing scipy.stats costs about 0.7 s in every process that does (every `rig` process that
    computes a flux did, for four quantiles): the package takes them from goniorig.analysis.quantiles."""
    found = []
    for m, f in MODULES.items():
        for node in ast.walk(ast.parse(f.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""] + [f"{node.module}.{a.name}" for a in node.names]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            found += [(m, n) for n in names if n == "scipy.stats" or n.startswith("scipy.stats.")]
    assert found == []
