"""The type stubs (`src/python/vbo/__init__.pyi`, parsed with `ast`)
against the module as built: the same public names at the top level and on
each class, each of the same kind (method, static method, property), with
the same parameters, and every runtime name documented."""

import ast
import inspect

import pytest

import vbo
from conftest import REPO

STUB = REPO / "src" / "python" / "vbo" / "__init__.pyi"


# What every class has at runtime, which the stub leaves to `object`;
# `__new__` is checked against the stub's `__init__`.
BOOKKEEPING = {"__doc__", "__module__", "__new__", "__repr__", "__dict__", "__weakref__"}


def public(name: str) -> bool:
    return not name.startswith("_") or name == "__version__"


def decorators(node: ast.FunctionDef) -> set[str]:
    return {d.id for d in node.decorator_list if isinstance(d, ast.Name)}


def stub_tree():
    return ast.parse(STUB.read_text(), filename=str(STUB))


def is_typed_dict(node: ast.ClassDef) -> bool:
    return any(isinstance(b, ast.Name) and b.id == "TypedDict" for b in node.bases)


def stub_classes() -> dict[str, ast.ClassDef]:
    """The stub's classes that exist at runtime (a TypedDict is only a type
    for checkers: the module returns plain dicts)."""
    return {
        n.name: n
        for n in stub_tree().body
        if isinstance(n, ast.ClassDef) and not is_typed_dict(n)
    }


def stub_members(cls: ast.ClassDef) -> dict[str, list[ast.FunctionDef]]:
    """Each member of a stub class: its definitions (several for an
    `@overload`ed method)."""
    members: dict[str, list[ast.FunctionDef]] = {}
    for node in cls.body:
        if isinstance(node, ast.FunctionDef):
            members.setdefault(node.name, []).append(node)
    return members


def stub_kind(defs: list[ast.FunctionDef]) -> str:
    marks = set().union(*(decorators(d) for d in defs))
    if "property" in marks:
        return "property"
    if "staticmethod" in marks:
        return "staticmethod"
    return "method"


def runtime_kind(cls: type, name: str) -> str:
    raw = inspect.getattr_static(cls, name)
    if isinstance(raw, staticmethod) or inspect.isbuiltin(raw):
        return "staticmethod"
    if inspect.isdatadescriptor(raw):
        return "property"
    return "method"


REQUIRED = "required"


def stub_parameters(defs: list[ast.FunctionDef]) -> list[tuple]:
    """(name, kind, default) of the parameters after `self`; for an
    overloaded method (name, kind) over every overload, in order of first
    appearance (each overload has its own defaults)."""
    seen: list[tuple] = []
    for d in defs:
        a = d.args
        positional = a.posonlyargs + a.args
        defaults = [REQUIRED] * (len(positional) - len(a.defaults)) + a.defaults
        params = list(zip(positional, ["positional"] * len(positional), defaults))
        params += zip(a.kwonlyargs, ["keyword"] * len(a.kwonlyargs), a.kw_defaults)
        if "staticmethod" not in decorators(d):
            params = params[1:]
        for arg, kind, default in params:
            if default is None:
                default = REQUIRED
            elif default != REQUIRED:
                default = ast.literal_eval(default)
            p = (arg.arg, kind) if len(defs) > 1 else (arg.arg, kind, default)
            if p not in seen:
                seen.append(p)
    return seen


def runtime_parameters(fn, with_defaults: bool) -> list[tuple]:
    kinds = {
        inspect.Parameter.POSITIONAL_ONLY: "positional",
        inspect.Parameter.POSITIONAL_OR_KEYWORD: "positional",
        inspect.Parameter.KEYWORD_ONLY: "keyword",
    }
    params = []
    for p in inspect.signature(fn).parameters.values():
        if p.name == "self":
            continue
        default = REQUIRED if p.default is inspect.Parameter.empty else p.default
        params.append((p.name, kinds[p.kind], default)[: 3 if with_defaults else 2])
    return params


def test_the_stub_declares_exactly_the_modules_public_names():
    tree = stub_tree()
    declared = set(stub_classes())
    declared |= {
        n.target.id
        for n in tree.body
        if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
    }
    declared |= {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    runtime = {n for n in dir(vbo) if public(n) and not inspect.ismodule(getattr(vbo, n))}
    assert declared == runtime == set(vbo.__all__)
    # The stub's type-only names (TypedDicts, aliases) are not at runtime,
    # so the split above is the right one.
    typing_only = {
        n.name for n in tree.body if isinstance(n, ast.ClassDef) and is_typed_dict(n)
    } | {
        t.id
        for n in tree.body
        if isinstance(n, ast.Assign)
        for t in n.targets
        if isinstance(t, ast.Name)
    }
    assert typing_only == {"Selection", "Prediction", "PhaseKind", "Phase", "_Path"}
    assert not any(hasattr(vbo, n) for n in typing_only)


@pytest.mark.parametrize("name", ["Optimizer", "Model"])
def test_each_class_has_the_stubs_members_of_the_same_kind(name):
    cls = getattr(vbo, name)
    members = stub_members(stub_classes()[name])
    runtime = set(cls.__dict__) - BOOKKEEPING
    assert set(members) - {"__init__"} == runtime, f"vbo.{name}"
    # A class the stub gives a constructor can be constructed, and only it.
    assert ("__init__" in members) == ("__new__" in cls.__dict__), f"vbo.{name}"
    for member, defs in members.items():
        if member == "__init__":
            continue
        assert stub_kind(defs) == runtime_kind(cls, member), f"vbo.{name}.{member}"


@pytest.mark.parametrize("name", ["Optimizer", "Model"])
def test_each_method_takes_the_stubs_parameters(name):
    cls = getattr(vbo, name)
    for member, defs in stub_members(stub_classes()[name]).items():
        if stub_kind(defs) == "property" or member == "__len__":
            continue
        fn = cls if member == "__init__" else getattr(cls, member)
        runtime = runtime_parameters(fn, with_defaults=len(defs) == 1)
        assert stub_parameters(defs) == runtime, f"vbo.{name}.{member}"


def test_ask_is_overloaded_as_it_behaves():
    defs = stub_members(stub_classes()["Optimizer"])["ask"]
    assert [ast.unparse(d.returns) for d in defs] == [
        "dict[str, float]",
        "list[dict[str, float]]",
    ]
    assert all("overload" in decorators(d) for d in defs)
    opt = vbo.Optimizer({"x": (0.0, 1.0)}, phases=[("random", 4)])
    one = opt.ask()
    assert isinstance(one, dict) and set(one) == {"x"}
    two = opt.ask(2)
    assert isinstance(two, list) and len(two) == 2
    assert all(isinstance(p, dict) and set(p) == {"x"} for p in two)
    assert opt.pending == two
    opt.tell(two[1], 1.0)
    assert opt.pending == [two[0]]


@pytest.mark.parametrize("name", ["Optimizer", "Model"])
def test_every_public_member_has_a_docstring_in_the_stub_and_at_runtime(name):
    cls = getattr(vbo, name)
    assert inspect.getdoc(cls), f"vbo.{name}"
    assert ast.get_docstring(stub_classes()[name]), f"stub {name}"
    for member, defs in stub_members(stub_classes()[name]).items():
        assert any(ast.get_docstring(d) for d in defs), f"stub {name}.{member}"
        if member != "__init__":
            raw = inspect.getattr_static(cls, member)
            assert inspect.getdoc(raw), f"vbo.{name}.{member}"
