"""Every import of the smgdiff package points down its layers (smgdiff.layers) and none goes in a
circle. The imports are read from the source (ast), so a lazy import inside a function counts."""
import ast
from pathlib import Path

import pytest

import smgdiff
from smgdiff.layers import LAYERS, describe, layer_of

PACKAGE = Path(smgdiff.__file__).parent


def module_name(path: Path, root: Path = PACKAGE) -> str:
    parts = ("smgdiff",) + path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_edges(root: Path = PACKAGE) -> dict[str, set[str]]:
    """{module: the smgdiff modules it imports}. `from X import name` names the module X.name
    when that is a module, else X."""
    files = {module_name(path, root): path for path in sorted(root.rglob("*.py"))}
    edges = {}
    for module, path in files.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        imported = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                imported |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[:len(package.split(".")) - node.level + 1]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module
                named = {f"{source}.{alias.name}" for alias in node.names} & files.keys()
                imported |= named or {source}
        edges[module] = {name for name in imported if name == "smgdiff" or name.startswith("smgdiff.")}
    return edges


def part_of(module: str) -> str:
    return module.split(".")[1] if "." in module else ""


def upward_edges(edges: dict[str, set[str]]) -> list[str]:
    """Imports of a part from a higher layer or from another part of its own layer."""
    found = []
    for module, imported in sorted(edges.items()):
        for target in sorted(imported):
            source_part, target_part = part_of(module), part_of(target)
            if source_part != target_part and layer_of(target_part) <= layer_of(source_part):
                found.append(f"{module} -> {target}")
    return found


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles between modules: each strongly connected group of more than one module
    (or a module importing itself), sorted."""
    index, low, stack, on_stack, groups, counter = {}, {}, [], set(), [], [0]

    def visit(node):
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for target in sorted(edges.get(node, ())):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1 or node in edges.get(node, ()):
                groups.append(sorted(group))

    for node in sorted(edges):
        if node not in index:
            visit(node)
    return sorted(groups)


def test_every_part_of_the_package_has_a_layer():
    parts = {part_of(module) for module in import_edges()}
    unplaced = sorted(part for part in parts if layer_of(part) is None)
    assert not unplaced, f"parts with no layer in smgdiff.layers: {unplaced}; the layers are\n{describe()}"


def test_imports_point_down_the_layers():
    upward = upward_edges(import_edges())
    assert not upward, ("imports that point up the layers or across one (smgdiff.layers):\n  "
                        + "\n  ".join(upward) + f"\nthe layers, top first:\n{describe()}")


def test_no_module_imports_in_a_circle():
    found = cycles(import_edges())
    assert not found, ("import cycles:\n  " + "\n  ".join(" <-> ".join(group) for group in found)
                       + f"\nthe layers, top first:\n{describe()}")


def test_the_checks_catch_an_upward_import_a_sideways_one_and_a_cycle(tmp_path):
    """A small package of the same shape with a model importing the server, models importing
    data (the same layer) and two motion modules importing each other."""
    files = {"__init__.py": "", "server/__init__.py": "", "server/protocol.py": "from ..motion import layout\n",
             "models/pipeline.py": "from ..server.protocol import Frames\nfrom ..data import windows\n",
             "data/windows.py": "", "motion/__init__.py": "from . import layout\n",
             "motion/layout.py": "from .clip import FPS\n", "motion/clip.py": "from smgdiff.motion import layout\n"}
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    edges = import_edges(tmp_path)
    assert edges["smgdiff.models.pipeline"] == {"smgdiff.server.protocol", "smgdiff.data.windows"}
    assert upward_edges(edges) == ["smgdiff.models.pipeline -> smgdiff.data.windows",
                                   "smgdiff.models.pipeline -> smgdiff.server.protocol"]
    assert cycles(edges) == [["smgdiff.motion.clip", "smgdiff.motion.layout"]]


@pytest.mark.parametrize("part, layer", [("__main__", "entry point"), ("cli", "cli"), ("eval", "bench, eval"), ("models", "models, data, render"),
                                         ("skeleton", "base")])
def test_the_layers_are_written_down_once_and_printed(part, layer):
    assert LAYERS[layer_of(part)][0] == layer
    assert f"{layer_of(part)}. {layer}:" in describe()
