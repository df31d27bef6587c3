"""The package's own layout rules, read from its source: modules use each other through
public names only, and no two modules import each other (also not from inside a
function, where a cycle would otherwise hide)."""

from __future__ import annotations

import ast
import pathlib

import primitives

ROOT = pathlib.Path(primitives.__file__).parent
# the compiled core is private to the package by design: every module may call it
CORE = "_primcore"


def _modules() -> dict[str, ast.Module]:
    return {
        ".".join(p.relative_to(ROOT).with_suffix("").parts): ast.parse(p.read_text(encoding="utf-8"))
        for p in sorted(ROOT.rglob("*.py"))
    }


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _owned(tree: ast.Module) -> set[str]:
    """The private names a module's classes define: methods, class attributes and the
    attributes their methods set on ``self``."""
    names: set[str] = set()
    for cls in (n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)):
        for n in ast.walk(cls):
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and _private(n.name):
                names.add(n.name)
            elif (
                isinstance(n, ast.Attribute)
                and isinstance(n.ctx, ast.Store)
                and isinstance(n.value, ast.Name)
                and n.value.id == "self"
                and _private(n.attr)
            ):
                names.add(n.attr)
            elif isinstance(n, (ast.Assign, ast.AnnAssign)):
                targets = n.targets if isinstance(n, ast.Assign) else [n.target]
                names.update(t.id for t in targets if isinstance(t, ast.Name) and _private(t.id))
    return names


def test_no_module_reads_another_modules_private_names():
    mods = _modules()
    owned = {m: _owned(t) for m, t in mods.items()}
    found = []
    for m, tree in mods.items():
        theirs = set().union(*(v for k, v in owned.items() if k != m)) - owned[m]
        for n in ast.walk(tree):
            if isinstance(n, ast.Attribute) and _private(n.attr):
                if isinstance(n.value, ast.Name) and n.value.id in ("self", "cls", CORE):
                    continue
                # a private name another module's class defines, or a private attribute of
                # anything but this module's own objects
                if n.attr in theirs or (isinstance(n.value, ast.Name) and n.attr not in owned[m]):
                    found.append(f"{m}:{n.lineno}: {ast.unparse(n)}")
            elif isinstance(n, ast.ImportFrom) and n.level >= 1 and n.module is not None:
                found += [f"{m}:{n.lineno}: imports {n.module}.{a.name}" for a in n.names if _private(a.name)]
    assert found == [], "private names used across modules:\n" + "\n".join(found)


def _imports(name: str, tree: ast.Module, known: set[str]) -> set[str]:
    """The package modules ``name`` imports anywhere in its code (functions included),
    leaving out imports for type checkers only."""
    typing_only = {
        id(x)
        for n in ast.walk(tree)
        if isinstance(n, ast.If) and "TYPE_CHECKING" in ast.unparse(n.test)
        for x in ast.walk(n)
    }
    package = name.split(".")[:-1]
    out = set()
    for n in ast.walk(tree):
        if id(n) in typing_only or not isinstance(n, ast.ImportFrom) or n.level == 0:
            continue
        base = package[: len(package) - (n.level - 1)]
        target = ".".join(base + ([n.module] if n.module else []))
        for cand in [target] + [f"{target}.{a.name}".lstrip(".") for a in n.names]:
            if cand in known and cand != name:
                out.add(cand)
    return out


def test_no_import_cycles_between_modules():
    mods = _modules()
    known = set(mods)
    graph = {m: _imports(m, t, known) - {"__init__"} for m, t in mods.items() if m != "__init__"}
    cycles = []
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                cycles.append(" -> ".join(path[path.index(d) :] + [d]))
            elif d not in state:
                visit(d, path + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert cycles == [], "modules that import each other:\n" + "\n".join(cycles)
    # the check sees function-local imports: the stream's object speed was one once
    assert "_features" in graph["stream"]
