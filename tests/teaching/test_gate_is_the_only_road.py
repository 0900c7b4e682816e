"""The safety gate by construction: no module but the gate sends anything to ``World.execute``.

The test reads the source (ast) of the whole library package and of examples/: every call
``<something>.execute(...)`` must sit in :mod:`teachable.teaching.gate`, be SQL (a string
statement, or in a module that talks to sqlite3), or be one of the named places where a teacher
moves the arm along its *own* path (a kinesthetic recording), which is not a prediction. The
thesis' reproduction has the same check of its own (reproduction/tests/test_reproduction_gate.py).
"""

import ast
from pathlib import Path

import teachable

PACKAGE = Path(teachable.__file__).parent
EXAMPLES = Path(__file__).parents[2] / "examples"
GATE = "teachable.teaching.gate"
#: (module prefix, function qualname): teachers moving the arm along their own paths.
TEACHERS_OWN_PATHS = {
    ("teachable.worlds", "KinestheticTeacher._record"),
    ("teachable.worlds", "PandaTeacher._record"),
}


def _module_name(path: Path) -> str:
    if path.is_relative_to(PACKAGE):
        parts = ("teachable",) + path.relative_to(PACKAGE).with_suffix("").parts
    else:
        parts = ("examples", path.stem)
    return ".".join(p for p in parts if p != "__init__")


def _imports_sqlite(tree: ast.AST) -> bool:
    for node in ast.walk(tree):
        if isinstance(node, ast.Import) and any(a.name == "sqlite3" for a in node.names):
            return True
        if isinstance(node, ast.ImportFrom) and node.module == "sqlite3":
            return True
    return False


def execute_calls(source: str, module: str) -> list[tuple[str, str, int]]:
    """Every ``.execute(`` call that is not SQL: (module, enclosing qualname, line)."""
    tree = ast.parse(source)
    sqlite = _imports_sqlite(tree)
    found = []

    def visit(node, scope):
        for child in ast.iter_child_nodes(node):
            inner = scope
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                inner = f"{scope}.{child.name}" if scope else child.name
            if (isinstance(child, ast.Call) and isinstance(child.func, ast.Attribute)
                    and child.func.attr == "execute"):
                first = child.args[0] if child.args else None
                is_sql = (isinstance(first, ast.JoinedStr)
                          or (isinstance(first, ast.Constant) and isinstance(first.value, str))
                          or sqlite)
                if not is_sql:
                    found.append((module, scope or "<module>", child.lineno))
            visit(child, inner)

    visit(tree, "")
    return found


def _allowed(module: str, qualname: str) -> bool:
    return module == GATE or any(module.startswith(prefix) and qualname == name
                                 for prefix, name in TEACHERS_OWN_PATHS)


def _all_calls() -> list[tuple[str, str, int]]:
    files = sorted(PACKAGE.rglob("*.py")) + sorted(EXAMPLES.rglob("*.py"))
    calls = []
    for path in files:
        calls += execute_calls(path.read_text(), _module_name(path))
    return calls


def test_only_the_gate_calls_world_execute():
    calls = _all_calls()
    outside = [f"{m}:{line} in {q}" for m, q, line in calls if not _allowed(m, q)]
    assert not outside, ("World.execute called outside the safety gate (route it through "
                         "Gate.execute_prediction): " + "; ".join(outside))
    # the walk really sees the gate's call, so this test cannot pass by finding nothing
    assert any(m == GATE for m, _, _ in calls)


def test_the_walk_flags_a_bypass_and_spares_sql():
    bypass = ("def run(world, skill, c, unc_max):\n"
              "    p = skill.predict(c)\n"
              "    if p.uncertainty < unc_max:\n"
              "        world.execute(p.mean, speed=1.0)\n")
    assert execute_calls(bypass, "teachable.loops.x") == [
        ("teachable.loops.x", "run", 4)]
    sql = "def f(db):\n    db.execute('SELECT 1')\n    db.execute(f'PRAGMA {x}')\n"
    assert execute_calls(sql, "teachable.anything") == []
    assert not _allowed("teachable.loops.x", "run")
    assert _allowed("teachable.worlds.arm", "KinestheticTeacher._record")


# ---------------------------------------------------------------------- "certain" in one place
#: The module that decides what is certain: the only one that compares against ``unc_max``.
CERTAINTY = "teachable.teaching.gate"


def _named_unc_max(node: ast.AST) -> bool:
    return ((isinstance(node, ast.Name) and node.id == "unc_max")
            or (isinstance(node, ast.Attribute) and node.attr == "unc_max"))


ORDERING = (ast.Lt, ast.LtE, ast.Gt, ast.GtE)


def unc_max_comparisons(source: str, module: str) -> list[tuple[str, int]]:
    """Every ordering comparison (``<``, ``<=``, ``>``, ``>=``; ``is None`` is no decision) one
    of whose operands is a name or attribute called ``unc_max``."""
    return [(module, node.lineno) for node in ast.walk(ast.parse(source))
            if isinstance(node, ast.Compare) and any(isinstance(op, ORDERING) for op in node.ops)
            and any(_named_unc_max(operand) for operand in [node.left, *node.comparators])]


def test_only_the_gate_compares_against_unc_max():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        found += unc_max_comparisons(path.read_text(), _module_name(path))
    outside = [f"{m}:{line}" for m, line in found if m != CERTAINTY]
    assert not outside, ("a comparison against unc_max outside the gate (ask the gate: "
                         "Gate.judge / Gate.certain): " + "; ".join(outside))
    assert any(m == CERTAINTY for m, _ in found)     # the walk sees the gate's own comparison


def test_the_unc_max_walk_flags_names_and_attributes_only():
    source = ("def f(u, unc_max, self, config):\n"
              "    a = u < unc_max\n"
              "    b = self.unc_max >= u\n"
              "    c = u < config['unc_max']\n"
              "    d = unc_max > 0 < u\n"
              "    e = 1 if unc_max is None else unc_max\n")
    assert unc_max_comparisons(source, "m") == [("m", 2), ("m", 3), ("m", 5)]
