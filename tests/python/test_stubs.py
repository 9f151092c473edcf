"""The type stubs name what the modules have, no more and no less: every public class,
function and constant of tpik._tpik and tpik.sim, and every public method and attribute of
each class, against the stubs read with `ast`; and every public object has a docstring."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest
import tpik
import tpik._tpik
import tpik.coop
import tpik.sim

PACKAGE = Path(tpik.__file__).parent


def stub_names(path: Path) -> dict[str, set[str] | None]:
    """Top-level names of a stub, each class with the set of its public members."""
    names: dict[str, set[str] | None] = {}
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.ClassDef):
            members = set()
            for item in node.body:
                if isinstance(item, ast.FunctionDef | ast.AsyncFunctionDef):
                    members.add(item.name)
                elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                    members.add(item.target.id)
            names[node.name] = {m for m in members if not m.startswith("_")}
        elif isinstance(node, ast.FunctionDef):
            names[node.name] = None
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names[node.target.id] = None
    return {k: v for k, v in names.items() if not k.startswith("_")}


def module_names(module) -> dict[str, set[str] | None]:
    names: dict[str, set[str] | None] = {}
    for name, obj in vars(module).items():
        if name.startswith("_") or inspect.ismodule(obj):
            continue
        if getattr(obj, "__module__", "") in ("typing", "collections.abc", "__future__"):
            continue  # the standard library's names the module imports
        if type(obj).__name__ == "_Feature":
            continue  # `from __future__ import annotations`
        if inspect.isclass(obj):
            names[name] = {m for m in dir(obj) if not m.startswith("_")}
        else:
            names[name] = None
    return names


@pytest.mark.parametrize(
    ("module", "stub"),
    [(tpik._tpik, "_tpik.pyi"), (tpik.sim, "sim.pyi"), (tpik.coop, "coop.pyi")],
    ids=["tpik._tpik", "tpik.sim", "tpik.coop"],
)
def test_the_stubs_name_what_the_module_has(module, stub):
    stubbed, actual = stub_names(PACKAGE / stub), module_names(module)
    stub_only = {n for n in stubbed if n not in actual and n not in ("Array", "Frame")}
    assert not stub_only, f"{stub} names what {module.__name__} lacks: {sorted(stub_only)}"
    missing = {n for n in actual if n not in stubbed}
    assert not missing, f"{stub} lacks {module.__name__}'s {sorted(missing)}"
    for name, members in stubbed.items():
        if members is None or actual.get(name) is None:
            continue
        assert members == actual[name], (
            f"{stub}: {name} stubs {sorted(members - actual[name])} that it lacks "
            f"and lacks {sorted(actual[name] - members)}"
        )


@pytest.mark.parametrize(
    "module", [tpik._tpik, tpik.sim, tpik.coop], ids=["tpik._tpik", "tpik.sim", "tpik.coop"]
)
def test_every_public_object_has_a_docstring(module):
    undocumented = []
    for name, members in module_names(module).items():
        obj = getattr(module, name)
        if members is None:
            if callable(obj) and not inspect.getdoc(obj):
                undocumented.append(name)
            continue
        if not inspect.getdoc(obj):
            undocumented.append(name)
        undocumented += [f"{name}.{m}" for m in members if not inspect.getdoc(getattr(obj, m))]
    assert not undocumented, f"no docstring: {undocumented}"
