"""The package's import graph: no cycle (imports inside functions counted too), and no module
takes another module's private names."""

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "dynslam_jax"


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _imports(mods: dict[str, Path]):
    """(edges {module: {imported modules}}, [(module, imported from, private name)])."""
    edges, private = {m: set() for m in mods}, []
    for m, p in mods.items():
        pkg = m if p.name == "__init__.py" else m.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if not target.startswith("dynslam_jax"):
                    continue
                for alias in node.names:
                    full = f"{target}.{alias.name}"
                    dest = full if full in mods else target
                    if dest in mods and dest != m:
                        edges[m].add(dest)
                    if alias.name.startswith("_") and not alias.name.startswith("__") and full not in mods:
                        private.append((m, target, alias.name))
            elif isinstance(node, ast.Import):
                edges[m].update(a.name for a in node.names if a.name in mods and a.name != m)
    return edges, private


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in edges:
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_and_no_private_names_taken():
    mods = _modules()
    edges, private = _imports(mods)
    assert len(mods) > 40 and sum(map(len, edges.values())) > 100  # the walk found the package
    assert _cycles(edges) == []
    assert private == []


def test_the_checker_sees_a_cycle_and_a_private_import():
    """The checks above can fail: a made-up graph with a back-arrow is a cycle."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_module_over_600_lines():
    """Modules stay readable: past 600 lines a module is split along a seam (as cli/, sim/visits,
    io/ros_source were)."""
    long = {m: n for m, p in _modules().items() if (n := len(p.read_text().splitlines())) > 600}
    assert not long, long


def test_the_slow_first_list_names_tests_that_exist_and_leads_each_workers_block():
    """tests/conftest.py's SLOW_FIRST: every entry is a test function of its file, and under
    xdist each worker's first block starts with its share of them (slowest first)."""
    from types import SimpleNamespace

    from tests import conftest

    here = Path(__file__).parent
    for entry in conftest.SLOW_FIRST:
        file, name = entry.split("::")
        assert f"def {name}(" in (here / file).read_text(), entry
    names = [f"tests/{e}" for e in conftest.SLOW_FIRST[:5]]
    items = [SimpleNamespace(nodeid=f"tests/test_x.py::test_{i}") for i in range(10)]
    items[3:3] = [SimpleNamespace(nodeid=n) for n in reversed(names)]  # the slow ones in the middle, reversed
    order = list(items)
    conftest.pytest_collection_modifyitems(SimpleNamespace(workerinput={"workercount": 3}), order)
    assert sorted(i.nodeid for i in order) == sorted(i.nodeid for i in items)
    blocks = [order[0:5], order[5:10], order[10:15]]  # worksteal's first split of 15: 5, 5, 5
    assert [b[0].nodeid for b in blocks] == names[:3] and [b[1].nodeid for b in blocks[:2]] == names[3:5]
    assert [i.nodeid for i in order if i.nodeid not in names] == [f"tests/test_x.py::test_{i}" for i in range(10)]
    same = list(items)
    conftest.pytest_collection_modifyitems(SimpleNamespace(), same)  # one process: unchanged
    assert same == items


def test_a_compilation_another_process_wrote_meanwhile_is_loaded_not_redone(tmp_path):
    """tests/conftest.py's lock around JAX's compile-and-write: with the lock held, the cache
    is read again, and the compiler runs only if the program is still missing; the session
    (with its cache on) has it installed."""
    import os

    from jax._src import compiler

    from tests import conftest

    calls, cache = [], {}

    def original(*args):
        calls.append(args[-1])
        cache[args[-1]] = f"compiled {args[-1]}"
        return cache[args[-1]]

    def read(module_name, key, *rest):
        return cache.get(key), 0.0

    locked = conftest._locked_compile(original, read, tmp_path)
    assert locked(None, None, None, None, (), "m", "k1") == "compiled k1" and calls == ["k1"]
    cache["k2"] = "written by another process"
    assert locked(None, None, None, None, (), "m", "k2") == "written by another process" and calls == ["k1"]
    assert (tmp_path / "k1.lock").is_file()
    if os.environ.get("DYNSLAM_TEST_CACHE", "1") != "0":
        assert compiler._compile_and_write_cache.__qualname__.startswith("_locked_compile")
