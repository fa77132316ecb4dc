"""The layers of ARCHITECTURE.md, enforced: which package may import which, no private names across
packages, no import cycles between packages or between the modules of one package, YADE only in
yade_scripts/.  Read from the source with ast (every import, also those inside functions)."""

import ast
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

GROUND = {"params", "runfolder"}
PHYSICS = {"swelling", "liquid", "measures"}
ALLOWED = {
    # ground floor: the parameter tables and the run folder
    "params": set(),
    "runfolder": set(),
    # starting YADE
    "launch": {"runfolder"},
    # physics and measures
    "swelling": GROUND,
    "liquid": {"params"},
    "measures": {"params"},
    "compaction": GROUND | {"measures"},
    "disintegration": GROUND | PHYSICS,
    # analysis and rendering of finished runs
    "analysis": GROUND | PHYSICS,
    # drivers of many runs
    "doe": GROUND | PHYSICS | {"launch", "compaction", "disintegration", "analysis"},
    "campaigns": GROUND | PHYSICS | {"launch", "compaction", "disintegration", "analysis", "doe"},
    # one formulation file through the pipeline, and a comparison of several
    "tablet": GROUND | PHYSICS | {"launch", "compaction", "disintegration", "analysis", "doe"},
    "testdata": GROUND | PHYSICS | {"disintegration"},  # the fake engine returns the Engine protocol's types
    # the YADE side: thin scripts over the pure modules (never launch, analysis, doe or campaigns)
    "yade_scripts": GROUND | PHYSICS | {"compaction", "disintegration", "yade_scripts"},
    "benchmarks": GROUND
    | PHYSICS
    | {"launch", "compaction", "disintegration", "analysis", "doe", "campaigns", "testdata"},
}
"""Project packages each package may import (besides itself); ARCHITECTURE.md draws the same table."""


def modules():
    """(package, module name, path) of every module of the project's packages, those of their subpackages too
    (``campaigns/break_up/plan.py`` is ``campaigns.break_up.plan`` of the package ``campaigns``)."""
    for pkg in ALLOWED:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            yield pkg, ".".join(path.relative_to(ROOT).with_suffix("").parts), path


def imports(pkg: str, module: str, path: Path):
    """(imported module, imported names, line) of every import in a module, relative ones resolved."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, [], node.lineno
        elif isinstance(node, ast.ImportFrom):
            names = [a.name for a in node.names]
            if node.level:  # the module's own package, then one up per further dot
                base = module.rsplit(".", 1)[0]
                if node.level > 1:
                    base = base.rsplit(".", node.level - 1)[0]
                if node.module:
                    yield f"{base}.{node.module}", names, node.lineno
                else:  # from . import a, b: the modules a, b of the package
                    for n in names:
                        yield f"{base}.{n}", [], node.lineno
            else:
                yield node.module, names, node.lineno


def edges():
    out = []
    for pkg, module, path in modules():
        for target, names, line in imports(pkg, module, path):
            out.append((pkg, module, path, target, names, line))
    return out


def project_package(target: str) -> str | None:
    top = target.split(".")[0]
    return top if top in ALLOWED else None


def test_no_package_imports_a_higher_layer():
    bad = []
    for pkg, module, path, target, _, line in edges():
        other = project_package(target)
        if other and other != pkg and other not in ALLOWED[pkg]:
            bad.append(
                f"{path.relative_to(ROOT)}:{line}: {pkg} imports {target} "
                f"(allowed: {sorted(ALLOWED[pkg]) or 'nothing'})"
            )
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def test_no_private_names_across_packages_or_modules():
    bad = []
    for pkg, module, path, target, names, line in edges():
        if project_package(target) is None or target == module:
            continue
        private = [n for n in names if n.startswith("_") and not n.startswith("__")]
        if private:
            bad.append(f"{path.relative_to(ROOT)}:{line}: imports private {private} from {target}")
    assert not bad, "\n".join(bad)


def test_only_yade_scripts_import_yade():
    bad = [
        f"{path.relative_to(ROOT)}:{line}: imports {target}"
        for pkg, _, path, target, _, line in edges()
        if target.split(".")[0] == "yade" and pkg != "yade_scripts"
    ]
    assert not bad, "\n".join(bad)


def _cycle(graph: dict) -> list | None:
    """A cycle of ``graph`` (node -> set of nodes) as a list of nodes, or None."""
    state, stack = {}, []

    def visit(n):
        state[n] = "open"
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == "open":
                return stack[stack.index(m) :] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = "done"
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def test_the_allowed_table_is_layered():
    graph = {p: {q for q in allowed if q != p} for p, allowed in ALLOWED.items()}
    assert _cycle(graph) is None


def test_no_import_cycles_between_packages():
    graph = defaultdict(set)
    for pkg, _, _, target, _, _ in edges():
        other = project_package(target)
        if other and other != pkg:
            graph[pkg].add(other)
    assert _cycle(graph) is None


@pytest.mark.parametrize("pkg", sorted(ALLOWED))
def test_no_import_cycles_inside_a_package(pkg):
    known = {module for p, module, _ in modules() if p == pkg}
    graph = defaultdict(set)
    for p, module, _, target, _, _ in edges():
        if p != pkg or module.endswith("__init__"):
            continue
        # ``from doe.spec import x`` and ``from .spec import x`` both import the module doe.spec
        while target and target not in known:
            target = target.rpartition(".")[0]
        if target and target != module and not target.endswith("__init__"):
            graph[module].add(target)
    assert _cycle(graph) is None, f"import cycle in {pkg}/: {' -> '.join(_cycle(graph))}"


def test_the_checker_sees_a_violation(tmp_path):
    """The ast reader finds relative, absolute and function-local imports (so a green run means something)."""
    src = tmp_path / "m.py"
    src.write_text("from . import sibling\nfrom .other import _private\ndef f():\n    import analysis.report\n")
    found = list(imports("measures", "measures.m", src))
    assert (
        ("measures.sibling", [], 1) in found
        and ("measures.other", ["_private"], 2) in found
        and ("analysis.report", [], 4) in found
    )
    assert "analysis" not in ALLOWED["measures"]
    # in a subpackage, one dot is the subpackage and two its parent
    sub = tmp_path / "n.py"
    sub.write_text("from .plan import x\nfrom ..plans import Record\nfrom .. import sections\n")
    found = list(imports("campaigns", "campaigns.sub.n", sub))
    assert ("campaigns.sub.plan", ["x"], 1) in found and ("campaigns.plans", ["Record"], 2) in found
    assert ("campaigns.sections", [], 3) in found
    assert ("campaigns", "campaigns.break_up.plan", ROOT / "campaigns" / "break_up" / "plan.py") in list(modules())
