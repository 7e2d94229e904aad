"""The package's layers, top to bottom. A module imports only from its own part (the first name
under smgdiff: `models`, `skeleton`, ...) or from a part of a lower layer: parts that share a
layer do not import each other, and no module imports in a circle. tests/test_layers.py walks
every import of the package and holds it to this list; a new part goes into one of the layers.
"""
LAYERS = (
    ("entry point", ("__main__",)),        # python -m smgdiff
    ("cli", ("cli",)),                     # every command's argument parsing
    ("bench, eval", ("bench", "eval")),    # benchmarks; the evaluation drives the controller
    ("server", ("server",)),               # protocol, sessions, transports, the replay client
    ("control, training", ("control", "training")),
    ("models, data, render", ("models", "data", "render")),
    ("motion", ("motion",)),               # the frame layout, windows, statistics, ball physics
    ("base", ("skeleton", "rotations", "skills", "errors", "atomic", "progress", "timing", "stages", "layers", "web",
              "safe_load", "")),
)


def layer_of(part: str) -> int | None:
    """The index in LAYERS (0 at the top) of a part; None for a part no layer names."""
    for index, (_, parts) in enumerate(LAYERS):
        if part in parts:
            return index
    return None


def describe() -> str:
    """The layers as lines, top first (the part "" is the package's own __init__)."""
    return "\n".join(f"  {index}. {name}: {', '.join(part or '__init__' for part in parts)}"
                     for index, (name, parts) in enumerate(LAYERS))
