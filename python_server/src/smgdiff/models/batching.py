"""Fixed batch shapes: the network passes run on a few batch sizes only, padded up to them.

A compiled function (torch.compile) is specialised to the shapes it was compiled for, and a CUDA
graph replays exactly the shapes it was captured with. The server batches however many players
fall due in a tick, and a generation with skill guidance stacks its guided variants on top, so
the batch a network pass sees changes from call to call. `FixedShapes` pads every call up to the
next of a few sizes (`BATCH_SIZES`) and cuts the padding off the output, so only those shapes ever
reach the function: each is compiled (or captured) once, at start (`Pipeline.warm_up`), and
serving never compiles again. A call above the largest size runs in chunks of the largest.

The sizes, 1 2 4 8 16 32: the server's batch is the players whose generation falls due in one
tick (one in 15 of the players, spread) plus their guided variants, so small sizes are the common
case and each of them is kept exact; the doubling wastes at most half a call, a quarter on
average, where a call costs most (at 32 rows a CPU pass is compute-bound); six sizes keep the
start's compiling to six per network function. Above 32 rows (32 players with their shots'
guided variants) chunks of 32 waste less than one pass of 64 would.

Padding rows repeat the last real row (values the network has seen: nothing overflows) and are cut
off before anything reads the output, so they never reach a real row: every operation in the
networks works item by item (attention within an item, layer norms per token, no batch
statistics), and the sampler combines the guidance terms on the cut outputs. They can change the
last float bits of a real row all the same (another matrix shape, another blocking of the
matmul): tests/test_batching.py states the tolerance.

A call with gradients on (contact guidance through the denoiser, `wrt="x_t"`) runs the plain
function, unpadded: the compiled graphs are frozen for inference and a CUDA graph records no
autograd.
"""
import dataclasses

import torch

BATCH_SIZES = (1, 2, 4, 8, 16, 32)


def check_sizes(sizes) -> tuple:
    """`sizes` as a sorted tuple of distinct positive ints; ValueError saying what is wrong."""
    sizes = tuple(sorted(set(int(size) for size in sizes)))
    if not sizes or sizes[0] < 1:
        raise ValueError(f"batch sizes must be positive integers, got {sizes}")
    return sizes


def padded_size(rows: int, sizes=BATCH_SIZES) -> int:
    """The smallest of `sizes` that holds `rows` rows (the largest, for more: they run in chunks)."""
    return next((size for size in sizes if size >= rows), sizes[-1])


def map_tensors(value, function):
    """`value` (a tensor, or lists, tuples and dataclasses of them: a condition, an encoded
    condition) with `function` applied to every tensor in it; anything else kept as it is."""
    if isinstance(value, torch.Tensor):
        return function(value)
    if isinstance(value, (list, tuple)):
        return type(value)(map_tensors(item, function) for item in value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.replace(value, **{field.name: map_tensors(getattr(value, field.name), function)
                                             for field in dataclasses.fields(value) if field.init})
    return value


def tensors_of(value) -> list:
    """Every tensor in `value`, in the order `map_tensors` visits them."""
    if isinstance(value, torch.Tensor):
        return [value]
    if isinstance(value, (list, tuple)):
        return [tensor for item in value for tensor in tensors_of(item)]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return [tensor for field in dataclasses.fields(value) if field.init
                for tensor in tensors_of(getattr(value, field.name))]
    return []


def leading_rows(value, rows: int):
    """`value` cut to its first `rows` items along the batch, the first dimension of every tensor
    (views: nothing is copied)."""
    return map_tensors(value, lambda tensor: tensor[:rows])


def fit_rows(value, rows: int):
    """`value` with exactly `rows` rows in every tensor: cut where it has more (a view), padded
    with copies of its last row where it has fewer; `value` itself where it has them already."""
    if all(tensor.shape[0] == rows for tensor in tensors_of(value)):
        return value

    def fit(tensor: torch.Tensor) -> torch.Tensor:
        if tensor.shape[0] >= rows:
            return tensor[:rows]
        return torch.cat([tensor, tensor[-1:].expand((rows - tensor.shape[0],) + tensor.shape[1:])])
    return map_tensors(value, fit)


def cat_rows(values: list):
    """Values of one layout (what `map_tensors` walks) joined along the batch, tensor by tensor."""
    if len(values) == 1:
        return values[0]
    parts = iter(zip(*(tensors_of(value) for value in values)))
    return map_tensors(values[0], lambda _: torch.cat(next(parts)))


def rows_of(value) -> int:
    return tensors_of(value)[0].shape[0]


class FixedShapes:
    """`function(*args)` called on batches of `sizes` rows only: the rows of the first argument
    are padded up to the next size (every other tensor argument fitted to the same rows: a
    condition may hold more rows than the first argument, its leading rows going with it), the
    output cut back to the real rows. `trim=False` keeps the padding rows in the output (after
    the real ones), for an output that feeds the next padded call (an encoded condition) without
    a copy. `runner(size, args)` runs the fitted call (default: `function(*args)`; a compiled
    function or `CudaGraphs`); it only ever sees the given sizes."""

    def __init__(self, function, sizes=BATCH_SIZES, trim: bool = True, runner=None):
        self.function, self.sizes, self.trim = function, check_sizes(sizes), trim
        self.runner = runner or (lambda size, args: function(*args))
        self.sizes_run: set[int] = set()      # the sizes the runner has been called with

    def __call__(self, *args):
        rows, largest = rows_of(args[0]), self.sizes[-1]
        if torch.is_grad_enabled() or rows == 0:
            return self.function(*args)
        outputs = []
        for start in range(0, rows, largest):
            real = min(largest, rows - start)
            size = padded_size(real, self.sizes)
            chunk = args if rows <= largest else map_tensors(args, lambda tensor: tensor[start:start + real])
            self.sizes_run.add(size)
            output = self.runner(size, fit_rows(chunk, size))
            outputs.append(leading_rows(output, real) if self.trim else output)
        return cat_rows(outputs)
