"""The structure holds: modules of a readable size, imports one way down the layers,
no private name used outside its module (docs/architecture.md describes the layers)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {
    "spot_framework": ROOT / "spot_framework",
    "spot_stages": ROOT / "plugins" / "spot_stages",
    "spot_baselines": ROOT / "baselines" / "spot_baselines",
    "spot_bgslibrary": ROOT / "plugins" / "bgslibrary" / "src" / "spot_bgslibrary",
}

LAYERS: list[tuple[str, list[str]]] = [
    # (layer, its modules and packages); a module belongs to its longest listed prefix
    ("foundation", ["errors", "strict_json", "_warnings", "_pool", "files", "specs", "types",
                    "geometry", "threads", "scoring.detection", "scoring.metrics",
                    "scoring.family"]),
    ("core", ["stages", "entries", "hookspecs", "registry", "methods", "spaces", "scale",
              "pipeline", "generic", "jobs"]),
    ("data and measures", ["datasets", "scoring"]),
    ("cells", ["bench", "recording", "preview", "strips", "evaluation"]),
    ("results", ["results", "report", "report_html"]),
    ("orchestration", ["runner", "tuning"]),
    ("interface", ["cli"]),
]  # fmt: skip
"""spot_framework's layers, lowest first: a module imports its own layer and those
below it. The package's ``__init__`` (the public API) and ``_worker_preload`` (which
warms a pool worker up by importing the framework) stand above them all."""

ABOVE_ALL = {"spot_framework", "spot_framework._worker_preload"}

MAX_LINES = 700
ALGORITHM_STAGES = {"spot_stages.history"}  # thesis algorithms kept whole, one per module


def modules() -> dict[str, Path]:
    found = {}
    for package, root in PACKAGES.items():
        for path in sorted(root.rglob("*.py")):
            parts = [package, *path.relative_to(root).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


def imports(path: Path, name: str, *, typing: bool = False) -> list[tuple[str, str, int]]:
    """(module imported, name imported or '', line) for every import, in functions too;
    not those for type checkers only (``if TYPE_CHECKING:``), which never run, unless
    ``typing``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if (
            not typing
            and isinstance(node, ast.If)
            and getattr(node.test, "id", None) == "TYPE_CHECKING"
        ):
            node.body = []
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name, "", node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            found += [(base, alias.name, node.lineno) for alias in node.names]
    return found


def layer_of(module: str) -> int | None:
    if not module.startswith("spot_framework.") or module in ABOVE_ALL:
        return None
    inner = module.removeprefix("spot_framework.")
    best: tuple[int, int] | None = None  # (prefix length, layer)
    for index, (_, members) in enumerate(LAYERS):
        for prefix in members:
            if inner == prefix or inner.startswith(prefix + "."):
                if best is None or len(prefix) > best[0]:
                    best = (len(prefix), index)
    return None if best is None else best[1]


def test_every_module_of_the_framework_has_a_layer():
    unplaced = [m for m in modules() if m.startswith("spot_framework.") and m not in ABOVE_ALL
                and layer_of(m) is None]  # fmt: skip
    assert unplaced == [], "add them to LAYERS (and to docs/architecture.md)"


def test_no_module_is_over_700_lines_outside_the_algorithm_stages():
    long = {
        name: count
        for name, path in modules().items()
        if (count := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES
        and name not in ALGORITHM_STAGES
    }
    assert long == {}, "split them by what they own"


def test_imports_go_down_the_layers_only():
    wrong = []
    for name, path in modules().items():
        mine = layer_of(name)
        if mine is None:
            continue
        for target, imported, line in imports(path, name):
            full = f"{target}.{imported}" if imported and target == "spot_framework" else target
            theirs = layer_of(full)
            if theirs is not None and theirs > mine:
                wrong.append(f"{path.relative_to(ROOT)}:{line}: {LAYERS[mine][0]} module "
                             f"{name} imports {full} ({LAYERS[theirs][0]})")  # fmt: skip
    assert wrong == [], "\n".join(wrong)


def import_graph(found: dict[str, Path], *, typing: bool) -> dict[str, set[str]]:
    """Each module's imports of the other modules of ``found``: ``from a import b`` is
    module ``a.b`` where that is a module, else ``a`` (a package's ``__init__``)."""
    graph: dict[str, set[str]] = {name: set() for name in found}
    for name, path in found.items():
        for target, imported, _ in imports(path, name, typing=typing):
            full = f"{target}.{imported}" if imported else target
            module = full if full in found else target if target in found else None
            if module is not None and module != name:
                graph[name].add(module)
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles of ``graph``: its strongly connected components of more than
    one module (Tarjan's algorithm, iterative), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


@pytest.mark.parametrize("typing", [False, True], ids=["run time", "type checking"])
def test_no_import_circle_inside_a_layer_or_across(typing):
    framework = {n: p for n, p in modules().items() if n.startswith("spot_framework")}
    assert circles(import_graph(framework, typing=typing)) == []


def test_the_circle_check_sees_a_circle_and_a_self_contained_tree():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e"}}
    assert circles(graph) == [["a", "b", "c"]]  # d leaves it; e imports only itself
    assert circles({"a": {"b"}, "b": set()}) == []


def test_the_scorers_and_the_datasets_know_nothing_of_each_other():
    # a measure reads per-frame values, a dataset makes them: what scores a dataset
    # (spot_framework.evaluation, the cells) stands above both
    wrong = []
    for name, path in modules().items():
        for mine, theirs in (("scoring", "datasets"), ("datasets", "scoring")):
            if not name.startswith(f"spot_framework.{mine}"):
                continue
            for target, imported, line in imports(path, name, typing=True):
                full = f"{target}.{imported}" if imported else target
                if f"spot_framework.{theirs}" in (target, full) or target.startswith(
                    f"spot_framework.{theirs}."
                ):
                    wrong.append(f"{path.relative_to(ROOT)}:{line}: {name} imports {full}")
    assert wrong == [], "\n".join(wrong)


def test_plugins_use_the_framework_and_not_each_other():
    wrong = []
    for name, path in modules().items():
        package = name.split(".")[0]
        for target, _, line in imports(path, name):
            other = target.split(".")[0]
            if (
                package != "spot_framework"
                and other in PACKAGES
                and other
                not in (
                    package,
                    "spot_framework",
                )
            ):
                wrong.append(f"{path.relative_to(ROOT)}:{line}: {name} imports {target}")
            if package == "spot_framework" and other in PACKAGES and other != package:
                wrong.append(f"{path.relative_to(ROOT)}:{line}: the core imports {target}")
    assert wrong == [], "\n".join(wrong)


def test_no_private_name_is_imported_from_another_module():
    wrong = []
    for name, path in modules().items():
        for target, imported, line in imports(path, name):
            if target.split(".")[0] in PACKAGES and imported.startswith("_"):
                if imported != "__version__":
                    wrong.append(f"{path.relative_to(ROOT)}:{line}: {imported} from {target}")
    assert wrong == [], "\n".join(wrong)


@pytest.mark.parametrize("check", [layer_of])
def test_the_layer_table_reads_the_longest_prefix(check):
    assert check("spot_framework.scoring.metrics") == 0  # foundation, not scoring's layer
    assert check("spot_framework.scoring.sequence") == 2
    assert check("spot_framework.cli.run") == 6
    assert check("spot_framework") is None


WRITE_METHODS = {"write_text", "write_bytes", "savefig", "tofile", "imwrite", "save", "savez"}
"""Calls that write a file: outside ``files`` only where the table below says why."""

OWN_TEMPORARY = {
    # (module, function): writes its own files.temporary_path, renamed whole when done
    ("spot_framework.recording", "__init__"),  # the MCAP writer streams into its temporary
    ("spot_framework.strips", "close"),  # OpenCV picks the format from the suffix
    # an append-only log: one row a call, flushed; a torn last line is repaired on reading
    ("spot_framework.tuning.log", "add"),
}


def _writes(path: Path) -> list[tuple[str, int, str]]:
    """(function, line, what) for each call in ``path`` that writes a file itself."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = []
    for function in [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]:
        for node in ast.walk(function):
            if not isinstance(node, ast.Call):
                continue
            callee = node.func
            if isinstance(callee, ast.Name) and callee.id == "open":
                mode = node.args[1] if len(node.args) > 1 else None
                mode = mode or next((k.value for k in node.keywords if k.arg == "mode"), None)
                text = mode.value if isinstance(mode, ast.Constant) else "r"
                if any(flag in str(text) for flag in "wax+"):
                    found.append((function.name, node.lineno, f"open(..., {text!r})"))
            elif isinstance(callee, ast.Attribute):
                # to_csv() with no path returns the text (then written atomically)
                to_a_path = bool(node.args) or any(k.arg == "path_or_buf" for k in node.keywords)
                if callee.attr in WRITE_METHODS or (callee.attr == "to_csv" and to_a_path):
                    found.append((function.name, node.lineno, f".{callee.attr}(...)"))
    return found


def test_every_file_is_written_through_the_atomic_helpers():
    """docs/architecture.md: every result file goes through files.atomic_write /
    atomic_open / save_figure, written under a temporary name and renamed whole."""
    strays = []
    for name, path in modules().items():
        if not name.startswith("spot_framework") or name == "spot_framework.files":
            continue
        for function, line, what in _writes(path):
            if (name, function) not in OWN_TEMPORARY:
                strays.append(f"{path.relative_to(ROOT)}:{line} {function}: {what}")
    assert not strays, "written outside spot_framework.files:\n" + "\n".join(strays)


def test_the_write_check_sees_each_kind_of_write(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text(
        "def f(p, fig, frame, cv2):\n"
        "    open(p, 'w')\n    open(p, mode='ab')\n    open(p)\n    p.write_text('x')\n"
        "    fig.savefig(p)\n    frame.to_csv(p)\n    frame.to_csv(index=False)\n"
        "    cv2.imwrite(p, frame)\n"
    )
    assert [what for _, _, what in _writes(probe)] == [
        "open(..., 'w')", "open(..., 'ab')", ".write_text(...)", ".savefig(...)",
        ".to_csv(...)", ".imwrite(...)",
    ]  # fmt: skip


SPEC_SEPARATORS = {":", ",", "="}
DATA_FILES = {
    # modules that split lines of data files by these characters, not spec strings
    "spot_framework.results",  # /proc/cpuinfo's "model name : ..." lines
    "spot_framework.datasets.mot",  # gt.txt's comma-separated fields
    "spot_framework.evaluation.boxes",  # prediction files' comma-separated fields
}


def _spec_splits(path: Path) -> list[tuple[int, str]]:
    """(line, call) for each ``.split``/``.partition`` (either side) by ':', ',' or '='."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr in ("split", "rsplit", "partition", "rpartition")
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and node.args[0].value in SPEC_SEPARATORS
        ):
            found.append((node.lineno, f".{node.func.attr}({node.args[0].value!r})"))
    return found


def test_only_specs_splits_spec_strings():
    """docs/architecture.md: spec strings have one grammar, ``specs.py``."""
    strays = [
        f"{path.relative_to(ROOT)}:{line} {call}"
        for name, path in modules().items()
        if name.startswith("spot_framework") and name != "spot_framework.specs"
        and name not in DATA_FILES
        for line, call in _spec_splits(path)
    ]  # fmt: skip
    assert not strays, "spec strings split outside specs.py:\n" + "\n".join(strays)
