"""The type stub (apps/python/axisid/__init__.pyi) lists what the module has: the same public
names, and for every function the same parameter names in the same order."""
import ast
import re

import axisid
from axisid import _axisid
from conftest import SOURCE

STUB = SOURCE / "apps/python/axisid/__init__.pyi"
ALIASES = {"PathLike", "ArrayLike", "FloatArray", "ColumnMap", "LogArg", "ModelArg"}


def stub_tree():
    return ast.parse(STUB.read_text())


def module_params(fn):
    first = fn.__doc__.split("\n", 1)[0]
    inside = first[first.index("(") + 1: first.rindex(") ->")]
    names = []
    for part in re.split(r",\s*(?![^\[]*\])", inside):
        part = part.strip()
        if part and part != "*":
            names.append(part.split(":")[0].strip())
    return names


def test_stub_names_match_the_module():
    tree = stub_tree()
    stub = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    module = {n for n in dir(_axisid) if not n.startswith("_")}
    assert stub == module
    assert (STUB.parent / "py.typed").exists()


def test_stub_function_parameters_match():
    for node in stub_tree().body:
        if isinstance(node, ast.FunctionDef):
            a = node.args
            stub = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
            assert stub == module_params(getattr(axisid, node.name)), node.name


def test_every_function_and_class_has_a_docstring_with_units_where_it_takes_them():
    for name in dir(_axisid):
        if name.startswith("_"):
            continue
        obj = getattr(_axisid, name)
        assert obj.__doc__ and len(obj.__doc__) > 20, name
    for fn in (axisid.simulate, axisid.fit, axisid.fk, axisid.errormap, axisid.calibrate):
        assert re.search(r"\[(s|rad|mm|Hz|u unit)\]|\[rad\]", fn.__doc__), fn.__name__
