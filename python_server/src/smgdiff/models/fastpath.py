"""The compiled execution path: the same models run through torch.compile (Inductor).

At batch 1 a denoising step is about a hundred small kernels on 45 tokens, and eager PyTorch
spends about as long dispatching them as computing. Inductor fuses the pointwise work (layer
norms, GELU, residual adds, the step embedding) into a few C++ loops; `freezing` turns the
weights into graph constants and folds what depends only on them; `cpp_wrapper` calls the
kernels from C++ instead of Python. It halves a step of the default fast model on the 2-core CPU;
the alternatives tried (TorchScript, ONNX Runtime, "max-autotune", bfloat16) did no better
(python_server/docs/models.md, "Sizes and execution paths"). `smgdiff bench model` times it.

The first call of each input shape compiles (tens of seconds on a 2-core CPU, less once
Inductor's on-disk cache is warm); later calls reuse the graph. Freezing applies when gradients
are off, as in sampling; a call with gradients on (contact guidance) gets its own unfrozen graph.
Each compiled model instance and each batch-size class counts towards torch._dynamo's recompile
limit (8 per function): a process that compiles more models than that runs the rest eagerly.
"""
import torch
from torch import nn

EXECUTION_PATHS = ("eager", "compile")
COMPILE_OPTIONS = {"freezing": True, "cpp_wrapper": True}


def compiled(module: nn.Module, *methods: str) -> nn.Module:
    """`module` with its forward and the named methods compiled, in place; outputs equal eager's
    to float rounding. Weights must not change afterwards (freezing keeps a copy)."""
    module.compile(options=COMPILE_OPTIONS)
    for name in methods:
        setattr(module, name, torch.compile(getattr(module, name), options=COMPILE_OPTIONS))
    return module
