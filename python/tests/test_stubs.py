"""The type stubs (python/lwrctl/*.pyi) say what the modules are: every public name they
declare is importable from the module, every member a stub class declares exists on the
class, and a class the stub calls an enum.IntEnum behaves as one (compares equal to ints)."""
import ast
import enum
import importlib
import os

import pytest

import lwrctl

STUB_DIR = os.path.dirname(lwrctl.__file__)
MODULES = ["model", "controller", "can"]


def stub_tree(name):
    with open(os.path.join(STUB_DIR, name + ".pyi")) as f:
        return ast.parse(f.read())


def public_declarations(tree):
    """(name, node) of the stub's top-level classes, functions and annotated names."""
    for node in tree.body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            yield node.name, node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            yield node.target.id, node


@pytest.mark.parametrize("module", MODULES)
def test_every_declared_name_is_importable(module):
    mod = importlib.import_module("lwrctl." + module)
    missing = [n for n, _ in public_declarations(stub_tree(module)) if not n.startswith("_") and not hasattr(mod, n)]
    assert missing == [], f"lwrctl.{module} lacks {missing} (declared in {module}.pyi)"
    # `from lwrctl.<module> import *` gives them too.
    exported = set(getattr(mod, "__all__", []))
    not_exported = [n for n, _ in public_declarations(stub_tree(module))
                    if not n.startswith("_") and exported and n not in exported]
    assert not_exported == [], f"lwrctl.{module}.__all__ lacks {not_exported}"


@pytest.mark.parametrize("module", MODULES)
def test_declared_members_exist(module):
    mod = importlib.import_module("lwrctl." + module)
    missing = []
    for name, node in public_declarations(stub_tree(module)):
        if not isinstance(node, ast.ClassDef) or name.startswith("_"):
            continue
        cls = getattr(mod, name)
        if isinstance(cls, type) and issubclass(cls, BaseException):
            continue  # their attributes are set on the instance
        for item in node.body:
            member = (item.name if isinstance(item, ast.FunctionDef)
                      else item.target.id if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name)
                      else item.targets[0].id if isinstance(item, ast.Assign) and isinstance(item.targets[0], ast.Name)
                      else None)
            if member and not hasattr(cls, member):
                missing.append(f"{name}.{member}")
    assert missing == [], missing


@pytest.mark.parametrize("module", MODULES)
def test_enum_bases_are_true(module):
    """A stub base enum.IntEnum promises int equality and isinstance(x, int)."""
    mod = importlib.import_module("lwrctl." + module)
    for name, node in public_declarations(stub_tree(module)):
        if not isinstance(node, ast.ClassDef):
            continue
        bases = {ast.unparse(b) for b in node.bases}
        if not bases & {"enum.IntEnum", "IntEnum"}:
            continue
        cls = getattr(mod, name)
        for item in node.body:
            if isinstance(item, ast.Assign):
                member, value = item.targets[0].id, ast.literal_eval(item.value)
                assert getattr(cls, member) == value, f"{name}.{member} == {value} is False, stub says IntEnum"
                assert isinstance(getattr(cls, member), int), f"{name}.{member} is no int"


def test_frame_as_the_stub_says():
    from lwrctl.model import FLANGE, Frame, Model
    assert Frame.TOOL != 7 and not isinstance(Frame.TOOL, int)  # the stub: no IntEnum
    assert int(Frame.TOOL) == 7 and Frame.TOOL.value == 7 and Frame(7) == Frame.TOOL
    assert Frame.TOOL.name == "TOOL" and set(Frame.__members__) >= {"LINK1", "TOOL"}
    assert FLANGE == Frame.LINK7
    import numpy as np
    T = Model().fk(np.zeros(7))
    assert np.array_equal(T[Frame.TOOL], T[7])  # operator.index
