"""The compiled execution path: the same models run through torch.compile (Inductor).

At batch 1 a denoising step is about a hundred small kernels on 45 tokens, and eager PyTorch
spends as long dispatching them as computing. Inductor fuses the pointwise work (layer norms,
GELU, residual adds, the step embedding) into a few C++ loops; `freezing` folds the weights into
the graph as constants, so the linear layers use prepacked oneDNN weights; `cpp_wrapper` calls the
kernels from C++ instead of Python. Measured with `smgdiff bench model`; the other candidates
(TorchScript, reduce-overhead and max-autotune modes) were slower or no faster, see the model card.

The first call of each input shape compiles (tens of seconds on a 2-core CPU, less once
Inductor's on-disk cache is warm); later calls reuse the graph. Freezing applies when gradients
are off, as in sampling; a call with gradients on (contact guidance) gets its own unfrozen graph.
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
