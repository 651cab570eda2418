"""The package's layout: its import graph has no cycle (but one, below), no module imports another
module's underscore name, no module holds more than 8% of the package's lines, and
``replication.runfiles`` imports nothing but the standard library.

The graph is read with ``ast`` from every module of the package, counting imports at any depth
(top level and inside functions): ``import replication.x``, ``from replication.x import y``
(an edge to ``replication.x.y`` where that is a module, else to ``replication.x``) and relative
imports (``from . import y``, ``from .x import y``).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "replication"
ALLOWED_CYCLES = [{"replication.env.rewards", "replication.env.world"}]
"""env/rewards.py names BattlefieldEnv in a type hint only (under TYPE_CHECKING); both are result
modules (replication.provenance.result_modules), whose code is left as it is."""
MAX_SHARE = 0.08
STDLIB_ONLY = ("replication.runfiles",)


def modules(package: Path = PACKAGE) -> dict[str, Path]:
    """Module name -> source file, for every module of the package (a package is its __init__)."""
    out = {}
    for path in sorted(package.rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        parts = list(path.relative_to(package.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def imports(name: str, path: Path, known: dict[str, Path]):
    """(modules of the package that ``name`` imports, its underscore-name imports, every top module
    it imports from outside the package)."""
    tree = ast.parse(path.read_text())
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    edges, private, outside, aliases = set(), [], set(), {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "replication":
                    edges.add(a.name)
                    if a.asname:
                        aliases[a.asname] = a.name
                else:
                    outside.add(a.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package[: len(package) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base.split(".")[0] != "replication":
                outside.add(base.split(".")[0])
                continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                if sub in known:  # `from replication import rundir`: the module itself
                    edges.add(sub)
                    aliases[a.asname or a.name] = sub
                else:
                    edges.add(base)
                    if a.name.startswith("_"):
                        private.append(f"{name}: from {base} import {a.name}")
    for node in ast.walk(tree):  # `R._name` on a module of the package bound to a name
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases \
                and node.attr.startswith("_") and not node.attr.startswith("__"):
            private.append(f"{name}: {node.value.id}.{node.attr} ({aliases[node.value.id]})")
    edges.discard(name)
    return edges & set(known), private, outside


def graph(package: Path = PACKAGE):
    known = modules(package)
    found = {m: imports(m, p, known) for m, p in known.items()}
    return known, {m: f[0] for m, f in found.items()}, [x for f in found.values() for x in f[1]], {m: f[2] for m, f in found.items()}


def cycles(edges: dict[str, set[str]]) -> list[set[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(comp)

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def line_counts(package: Path = PACKAGE) -> dict[str, int]:
    return {m: len(p.read_text().splitlines()) for m, p in modules(package).items()}


def oversized(package: Path = PACKAGE, share: float = MAX_SHARE) -> dict[str, int]:
    lines = line_counts(package)
    total = sum(lines.values())
    return {m: n for m, n in lines.items() if n > share * total}


def test_the_import_graph_has_no_cycle_but_the_allowed_one():
    _, edges, _, _ = graph()
    bad = [sorted(c) for c in cycles(edges) if c not in ALLOWED_CYCLES]
    assert not bad, f"import cycles: {bad}"


def test_no_module_imports_another_modules_underscore_name():
    _, _, private, _ = graph()
    assert not private, "private names imported across modules:\n" + "\n".join(private)


def test_no_module_holds_more_than_8_percent_of_the_package():
    big = oversized()
    total = sum(line_counts().values())
    assert not big, f"modules above {MAX_SHARE:.0%} of {total:,} lines: {big}"


@pytest.mark.parametrize("name", STDLIB_ONLY)
def test_runfiles_imports_nothing_but_the_standard_library(name):
    known, edges, _, outside = graph()
    assert not edges[name], f"{name} imports {sorted(edges[name])}"
    assert outside[name] <= set(sys.stdlib_module_names) | {"__future__"}, sorted(outside[name])


def test_importing_the_file_names_imports_no_third_party_package():
    import subprocess

    code = ("import sys, replication.runfiles; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'numpy', 'pandas', 'safetensors')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=PACKAGE.parent)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_checks_find_a_cycle_a_private_import_and_an_oversized_module(tmp_path):
    pkg = tmp_path / "replication"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from replication import b\n")
    (pkg / "b.py").write_text("def f():\n    from replication.a import _hidden\n")
    (pkg / "sub" / "c.py").write_text("from . import d\n")
    (pkg / "sub" / "d.py").write_text("from replication.sub import c\nc._x\n" + "x = 1\n" * 40)
    _, edges, private, _ = graph(pkg)
    assert sorted(map(sorted, cycles(edges))) == [["replication.a", "replication.b"],
                                                   ["replication.sub.c", "replication.sub.d"]]
    assert private == ["replication.b: from replication.a import _hidden", "replication.sub.d: c._x (replication.sub.c)"]
    assert set(oversized(pkg)) == {"replication.sub.d"}


FILE_READS = {"open", "read_text", "read_bytes", "read_csv", "load", "loads", "load_run", "load_test_log", "load_seed",
              "seed_data", "load_families", "read"}
"""Calls that read a file (or load runs from data/)."""
STUDY_PARTS = ("design", "rules", "read", "report", "cli")
"""The modules of every study of the wing (replication/studies/NAME/)."""
STUDIES = sorted(p.name for p in (PACKAGE / "studies").iterdir() if (p / "__init__.py").exists())
PURE = ("replication.stats", "replication.counts", *(f"replication.studies.{name}.rules" for name in STUDIES))
"""Modules that compute on runs already read: the claims' rules, the statistics they use, the
counts of a run, and each study's rules."""


def file_reads(path: Path) -> list[str]:
    """The calls in a module that read files or load runs, and its imports of pathlib and the loaders."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else None
            if name in FILE_READS:
                found.append(f"line {node.lineno}: {name}(...)")
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = {a.name for a in node.names}
            if node.module == "pathlib" or names & FILE_READS:
                found.append(f"line {node.lineno}: from {node.module} import {', '.join(sorted(names))}")
    return found


@pytest.mark.parametrize("name", PURE)
def test_the_claim_rules_read_no_file(name):
    assert not file_reads(modules()[name]), file_reads(modules()[name])


def test_every_study_has_the_parts_of_the_wing():
    from replication.studies.catalog import COMMANDS
    from replication.studies.catalog import STUDIES as CATALOGUED

    assert STUDIES == ["claims", "headroom", "mechanism", "sensitivity"]
    for name in STUDIES:
        parts = {p: (PACKAGE / "studies" / name / f"{p}.py").exists() for p in STUDY_PARTS}
        assert parts == dict.fromkeys(STUDY_PARTS, True), name
    assert sorted(s.NAME for s in CATALOGUED) == STUDIES == sorted(COMMANDS)
    for study in CATALOGUED:
        assert callable(study.brief) and callable(study.section), study.NAME
        assert COMMANDS[study.NAME] and all(callable(f) for f in COMMANDS[study.NAME].values()), study.NAME


def test_the_purity_check_finds_a_read(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("from pathlib import Path\nfrom replication.studies.claims.read import load_seed\n"
                   "def rule(d):\n    return Path('x').read_text(), load_seed('data')\n")
    assert [x.split(":")[0] for x in file_reads(src)] == ["line 1", "line 2", "line 4", "line 4"]


SHARED_NAMES = {
    "fmt": "paper.fmt prints a paper number as the paper does; stats.fmt prints ours to given digits",
    "load_policy": "the package's entry point (replication.load_policy) is rundir's, imported when called",
    "section": "a study's lines of REPORT.md: a name of the studies' protocol (replication.studies.catalog)",
    "brief": "a study's sentences near the top of REPORT.md: a name of the studies' protocol",
    "NAME": "a study's name: a name of the studies' protocol",
    "COMMANDS": "a study's commands (its cli module), and the catalogue of every study's",
    "tables": "the tables a study writes into results/tables/: a name of the studies' protocol",
}
"""Public names defined at the top level of more than one module, and why each may be."""


def top_level_names(package: Path = PACKAGE) -> dict[str, list[str]]:
    """Public name -> modules defining it at their top level (functions, classes, assignments)."""
    found: dict[str, list[str]] = {}
    for mod, path in modules(package).items():
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                names = [node.name]
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                names = [t.id for t in targets if isinstance(t, ast.Name)]
            else:
                names = []
            for n in names:
                if not n.startswith("_") and n not in ("main", "__all__"):
                    found.setdefault(n, []).append(mod)
    return found


def test_each_public_name_means_one_thing():
    twice = {n: m for n, m in top_level_names().items() if len(m) > 1 and n not in SHARED_NAMES}
    assert not twice, f"names defined in several modules: {twice}"
