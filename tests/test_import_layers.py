"""The package's modules import each other without a circle (also through imports inside
functions, which hide a circle from the import system but not from a reader), and the
models do not depend on the controllers."""

import ast
import os

import tmrac

PACKAGE = os.path.dirname(tmrac.__file__)
MODULES = {f[:-3] for f in os.listdir(PACKAGE) if f.endswith(".py") and f != "__init__.py"}


def imports_of(module):
    """The package modules `module` imports anywhere in its source."""
    with open(os.path.join(PACKAGE, module + ".py"), encoding="utf-8") as fh:
        tree = ast.parse(fh.read())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                found.add(node.module.split(".")[0])
            else:  # from . import a, b
                found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "tmrac" and len(parts) > 1:
                    found.add(parts[1])
    return found & MODULES


GRAPH = {m: imports_of(m) for m in MODULES}


def reachable(start):
    seen, todo = set(), [start]
    while todo:
        for nxt in GRAPH[todo.pop()]:
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def test_the_graph_is_read():
    # Guards the test itself: these edges exist, so the parsing above finds imports.
    assert {"controllers", "_from_control"} <= GRAPH["interop"]
    assert {"controllers", "models"} <= GRAPH["simulation"]


def test_no_module_imports_itself_through_others():
    circles = sorted(m for m in MODULES if m in reachable(m))
    assert circles == [], f"import circles through {circles}: {GRAPH}"


def test_models_and_inbound_conversion_do_not_need_the_controllers():
    for module in ("models", "_from_control"):
        assert "controllers" not in reachable(module), module
        assert "interop" not in reachable(module), module


def test_inbound_names_stay_public_in_interop():
    from tmrac import _from_control, interop

    assert interop.siso_state_space is _from_control.siso_state_space
    assert interop.is_control_model is _from_control.is_control_model
