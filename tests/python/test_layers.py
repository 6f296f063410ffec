"""The package's layers read off its imports (ast, no import run): no import cycle among the modules of
python/linktrack, and no library module imports the command line (linktrack.cli and below)."""
import ast
import pathlib

PKG = pathlib.Path(__file__).resolve().parents[2] / "python" / "linktrack"


def import_graph(pkg_dir: pathlib.Path, pkg: str = "linktrack") -> dict[str, set[str]]:
    """module -> the package's modules it imports (at the top or inside functions)."""
    mods = {}
    for path in pkg_dir.rglob("*.py"):
        parts = list(path.relative_to(pkg_dir).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join([pkg] + parts)] = path
    edges = {m: set() for m in mods}
    for m, path in mods.items():
        base = m if path.name == "__init__.py" else m.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                b = base
                for _ in range(max(node.level - 1, 0)):
                    b = b.rsplit(".", 1)[0]
                mod = (b + ("." + node.module if node.module else "")) if node.level else (node.module or "")
                names = [mod] + [mod + "." + a.name for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            # The package itself (re-exports in __init__) is not an edge: every module sits below it.
            edges[m] |= {t for t in names if t in mods and t not in (m, pkg)}
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    out, seen, stack, on = [], set(), [], set()

    def visit(u):
        seen.add(u), stack.append(u), on.add(u)
        for v in sorted(edges[u]):
            if v in on:
                out.append(stack[stack.index(v):] + [v])
            elif v not in seen:
                visit(v)
        stack.pop(), on.discard(u)

    for u in sorted(edges):
        if u not in seen:
            visit(u)
    return out


def is_cli(m: str) -> bool:
    return m == "linktrack.cli" or m.startswith("linktrack.cli.") or m == "linktrack.__main__"


def test_the_checks_see_a_cycle_and_a_library_to_cli_import(tmp_path):
    pkg = tmp_path / "linktrack"
    (pkg / "cli").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from .a import x\n")
    (pkg / "a.py").write_text("from .b import y\n")
    (pkg / "b.py").write_text("def f():\n    from . import a\n    from .cli.run import main\n")
    (pkg / "cli" / "__init__.py").write_text("")
    (pkg / "cli" / "run.py").write_text("import argparse\nfrom .. import _core\n")
    (pkg / "_core.py").write_text("")
    g = import_graph(pkg)
    assert g["linktrack.b"] == {"linktrack.a", "linktrack.cli.run"} and g["linktrack.cli.run"] == {"linktrack._core"}
    assert cycles(g) == [["linktrack.a", "linktrack.b", "linktrack.a"]]
    assert [m for m, t in g.items() if not is_cli(m) and any(is_cli(x) for x in t)] == ["linktrack.b"]


def test_no_import_cycle():
    found = cycles(import_graph(PKG))
    assert found == [], "import cycles: " + "; ".join(" -> ".join(c) for c in found)


def test_library_modules_do_not_import_the_command_line():
    g = import_graph(PKG)
    bad = sorted(m for m, targets in g.items() if not is_cli(m) and any(is_cli(t) for t in targets))
    assert bad == [], f"library modules that import the command line: {bad}"
