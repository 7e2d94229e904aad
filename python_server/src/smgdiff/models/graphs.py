"""CUDA graphs of the network passes: each padded batch size captured once, then replayed.

At batch 1 on a GPU a denoising step is about a hundred small kernels, each launched from Python:
the launches, not the arithmetic, set its time. A CUDA graph records the kernels of one call once
and replays them with one launch. It needs the same shapes every call (the fixed batch sizes of
smgdiff.models.batching), inputs in fixed buffers (copied in before each replay), outputs in
fixed buffers (copied out after it: the next replay overwrites them), and a few calls on a side
stream before the capture (lazy initialisation, cuBLAS workspaces: work a capture may not do).

`CudaGraphs` is the runner `FixedShapes` calls: one `StaticCall` per input layout (the batch
size, every shape and dtype). With `capture=False` it keeps all of that bookkeeping and runs the
function on the static buffers instead of replaying a graph: that is how it is tested on a CPU.
If a capture fails (an operation a graph cannot hold, no GPU), it says so once in the log and
runs the function eagerly from then on. The noise, the guidance and everything else around the
network passes stay outside the graphs.
"""
import logging

import torch

from .batching import map_tensors, tensors_of

log = logging.getLogger(__name__)
WARMUP_CALLS = 3      # untimed calls on a side stream before a capture


def layout(args) -> tuple:
    """What a call's graph depends on: each tensor's shape, dtype and device, in order (a network
    function's arguments keep one structure; an optional tensor left out shows as one fewer)."""
    return tuple((tensor.shape, tensor.dtype, tensor.device) for tensor in tensors_of(args))


def capture_graph(function, inputs):
    """(graph, outputs) of `function(*inputs)`: warmed up on a side stream, then captured. GPU only."""
    side = torch.cuda.Stream()
    side.wait_stream(torch.cuda.current_stream())
    with torch.cuda.stream(side):
        for _ in range(WARMUP_CALLS):
            function(*inputs)
    torch.cuda.current_stream().wait_stream(side)
    graph = torch.cuda.CUDAGraph()
    with torch.cuda.graph(graph):
        outputs = function(*inputs)
    return graph, outputs


class StaticCall:
    """One input layout's static input buffers and outputs, and its graph (None: not captured,
    the function runs on the buffers)."""

    def __init__(self, function, args, capture: bool):
        self.function = function
        self.inputs = map_tensors(args, torch.clone)
        self.graph, self.outputs = capture_graph(function, self.inputs) if capture else (None, None)
        self.calls = 0

    def __call__(self, args):
        for buffer, value in zip(tensors_of(self.inputs), tensors_of(args)):
            buffer.copy_(value)
        if self.graph is None:
            self.outputs = self.function(*self.inputs)
        else:
            self.graph.replay()
        self.calls += 1
        return map_tensors(self.outputs, torch.clone)


class CudaGraphs:
    """A `FixedShapes` runner that replays a CUDA graph of `function` per input layout, capturing
    it on the layout's first call (`capture=False`: the same buffers, no graph)."""

    def __init__(self, function, name: str, capture: bool = True):
        self.function, self.name, self.capture = function, name, capture
        self.calls: dict[tuple, StaticCall] = {}
        self.failure: str | None = None      # why a capture failed; the function then runs eagerly

    def __call__(self, size: int, args):
        if self.failure is not None:
            return self.function(*args)
        key = layout(args)
        static = self.calls.get(key)
        if static is None:
            try:
                static = self.calls[key] = StaticCall(self.function, args, self.capture)
            except Exception as error:   # whatever a capture raises, serving goes on eagerly
                self.failure = f"{type(error).__name__}: {error}"
                log.warning("CUDA graph capture of %s at batch %d failed (%s); %s runs eagerly from now on",
                            self.name, size, self.failure, self.name)
                return self.function(*args)
        return static(args)
