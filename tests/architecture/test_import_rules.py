"""The cell seam's import rules (issue 16, docs: README "Layout"): policies/ talks to a
`robots.cell.Cell` and never to the simulator; robots/ knows neither policies/ nor perception/.

Checked on the source: every import statement (also those inside functions), relative imports
resolved against the file's package, and `importlib.import_module` / `__import__` calls on a
literal name (a computed name is refused), so neither a lazy, a relative nor a dynamic import
can slip through."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


#: What a computed module name (not a string literal) is recorded as: the checker cannot judge it.
COMPUTED = "<computed>"
_DYNAMIC = {"import_module", "__import__"}     # importlib.import_module, a local alias of it, __import__


def _module_of(path: Path, root: Path) -> tuple[str, bool]:
    """The dotted module name of `path` under `root`, and whether it is a package's __init__."""
    rel = path.relative_to(root).with_suffix("")
    parts = list(rel.parts)
    is_pkg = parts[-1] == "__init__"
    return ".".join(parts[:-1] if is_pkg else parts), is_pkg


def _absolute(name: str | None, level: int, module: str, is_pkg: bool) -> str:
    """`from <level dots><name>` in `module`, made absolute (PEP 328)."""
    if level == 0:
        return name or ""
    package = module.split(".") if is_pkg else module.split(".")[:-1]
    base = package[:len(package) - (level - 1)] if level > 1 else package
    return ".".join([*base, name] if name else base)


def _dynamic_name(call: ast.Call, module: str, is_pkg: bool) -> str | None:
    """The module an `importlib.import_module(...)` / `__import__(...)` call imports, or COMPUTED."""
    f = call.func
    fname = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else None
    if fname not in _DYNAMIC or not call.args:
        return None
    arg = call.args[0]
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        name = arg.value
        if name.startswith("."):       # import_module(".x", package="a.b")
            level = len(name) - len(name.lstrip("."))
            pkg = call.args[1] if len(call.args) > 1 else next((k.value for k in call.keywords if k.arg == "package"), None)
            if isinstance(pkg, ast.Constant) and isinstance(pkg.value, str):
                return _absolute(name[level:] or None, level, pkg.value, True)
            return COMPUTED
        return name
    if (isinstance(arg, ast.JoinedStr) and arg.values and isinstance(arg.values[0], ast.FormattedValue)
            and isinstance(arg.values[0].value, ast.Name) and arg.values[0].value.id == "__name__"):
        return f"{module}.{COMPUTED}"    # a submodule of the module itself (perception/models' registry)
    return COMPUTED


def _imports(path: Path, root: Path = ROOT) -> list[tuple[int, str]]:
    """Every module `path` imports: import statements (also inside functions), relative imports
    made absolute, and `importlib.import_module` / `__import__` calls (a computed name: COMPUTED)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    try:
        module, is_pkg = _module_of(path, root)
    except ValueError:                 # a file outside the tree (the checker's own tests): top level
        module, is_pkg = path.stem, False
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node.module, node.level, module, is_pkg)
            out.append((node.lineno, base))
            if node.level:             # `from . import sim`: the names may be submodules
                out += [(node.lineno, f"{base}.{a.name}") for a in node.names if a.name != "*"]
        elif isinstance(node, ast.Call):
            name = _dynamic_name(node, module, is_pkg)
            if name is not None:
                out.append((node.lineno, name))
    return out


def _violations(room: str, forbidden: tuple[str, ...]) -> list[str]:
    bad = []
    for path in sorted((ROOT / room).rglob("*.py")):
        for line, name in _imports(path):
            if any(name == f or name.startswith(f + ".") for f in forbidden):
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    return bad


def test_policies_never_import_the_simulator():
    assert _violations("policies", ("robots.sim", "robots.sim_ur5", "pybullet", "pybullet_data")) == []


def test_robots_import_neither_policies_nor_perception_nor_app():
    assert _violations("robots", ("policies", "perception", "app")) == []


def test_the_checker_sees_imports_inside_functions(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def g():\n    from robots.sim import world\n    import pybullet as p\n")
    assert [n for _, n in _imports(f)] == ["robots.sim", "pybullet"]


def test_the_checker_resolves_relative_imports_and_importlib(tmp_path):
    """`from ..sim import world` in policies/x/m.py is robots.sim only if it resolves; a relative
    import out of policies into robots and an importlib call are each caught by the rule."""
    pkg = tmp_path / "policies" / "inner"
    pkg.mkdir(parents=True)
    f = pkg / "m.py"
    f.write_text("from . import helper\nfrom .. import curling\nfrom ..x import y\n"
                 "import importlib\ndef g(name):\n    importlib.import_module('robots.sim.world')\n"
                 "    __import__('pybullet')\n    importlib.import_module('.lane', 'robots.sim')\n"
                 "    importlib.import_module(name)\n")
    names = sorted(n for _, n in _imports(f, tmp_path))
    assert names == sorted(["policies.inner", "policies.inner.helper", "policies", "policies.curling", "policies.x",
                            "policies.x.y", "importlib", "robots.sim.world", "pybullet", "robots.sim.lane", COMPUTED])
    init = tmp_path / "robots" / "sim" / "__init__.py"
    init.parent.mkdir(parents=True)
    init.write_text("from .. import cell\nfrom ...policies import curling\n")
    assert sorted(n for _, n in _imports(init, tmp_path)) == ["policies", "policies.curling", "robots",
                                                             "robots.cell"]


def test_every_dynamic_import_in_the_rooms_names_its_module():
    """No room imports a module whose name the checker cannot read (importlib on a computed name)."""
    computed = [f"{p.relative_to(ROOT)}:{line}" for room in ("policies", "robots", "reasoning", "perception")
                for p in sorted((ROOT / room).rglob("*.py")) for line, n in _imports(p) if n == COMPUTED]
    assert computed == []


@pytest.mark.parametrize("room", ["policies", "robots", "reasoning", "perception"])
def test_no_room_imports_app(room):
    assert _violations(room, ("app",)) == []
