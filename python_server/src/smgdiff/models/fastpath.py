"""The execution paths of the network passes: eager, padded to fixed batch sizes, compiled.

- `eager`: the modules as they are, at any batch size.
- `padded`: every network call padded to the fixed batch sizes (smgdiff.models.batching), run
  eagerly; on a GPU each size is captured in a CUDA graph (smgdiff.models.graphs). On a CPU it
  shows what the padding alone costs.
- `compile`: padded, and each network function compiled (torch.compile, Inductor) once per
  batch size, at start (`Pipeline.warm_up`), so serving never compiles.

At batch 1 a denoising step is about a hundred small kernels on 45 tokens, and eager PyTorch
spends about as long dispatching them as computing. Inductor fuses the pointwise work (layer
norms, GELU, residual adds, the step embedding) into a few C++ loops; `freezing` turns the
weights into graph constants and folds what depends only on them; `cpp_wrapper` calls the
kernels from C++ instead of Python. It halves a step of the default fast model on the 2-core CPU;
the alternatives tried (TorchScript, ONNX Runtime, "max-autotune", bfloat16) did no better
(python_server/docs/models.md, "Sizes and execution paths"). `smgdiff bench model` times it.

Each batch size compiles once (tens of seconds on a 2-core CPU; Inductor's on-disk cache,
under the system's temporary folder, makes a later start shorter). `dynamic=False` keeps every
graph specialised to its size (torch would otherwise switch to a dynamic-shape graph after the
second size, slower at batch 1). Freezing applies when gradients are off, as in sampling; a call
with gradients on runs the plain module (smgdiff.models.batching).
"""
import torch
import torch._dynamo

EXECUTION_PATHS = ("eager", "padded", "compile")
PADDED_PATHS = ("padded", "compile")
COMPILE_OPTIONS = {"freezing": True, "cpp_wrapper": True}
# Graphs torch._dynamo keeps per function before it gives up and runs it eagerly (torch's default
# 8): each batch size is one, and so is each model instance (a benchmark builds several).
RECOMPILE_LIMIT = 64


def compiled_function(function):
    """`function` (a module's forward or encode) compiled for fixed shapes; outputs equal eager's
    to float rounding. The module's weights must not change afterwards (freezing keeps a copy)."""
    torch._dynamo.config.recompile_limit = max(torch._dynamo.config.recompile_limit, RECOMPILE_LIMIT)
    return torch.compile(function, dynamic=False, options=COMPILE_OPTIONS)


def default_execution(device: str) -> str:
    """The server's path by default on `device`. On a CPU, eager: `smgdiff bench model
    --served-only` measured the compiled path no faster served (python_server/docs/performance.md,
    "Fixed batch sizes"), and it costs minutes of compiling at start. On a GPU, padded with CUDA
    graphs, which is what the graphs are for (its figures are still to be measured there)."""
    return "padded" if device == "cuda" else "eager"
