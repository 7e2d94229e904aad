"""The generation window: 10 past frames, then 45 future frames, relative to the last past one.

Training cuts windows of this shape (smgdiff.data.windows), the models condition on the past and
generate the future, and the controller keeps the past of each player in it.
"""
PAST = 10
FUTURE = 45
WINDOW = PAST + FUTURE
ANCHOR_FRAME = PAST - 1  # the last past frame: windows are expressed relative to it


def window_count(frames: int, stride: int = 1) -> int:
    return max(0, (frames - WINDOW) // stride + 1)


def window_starts(frames: int, stride: int = 1) -> range:
    return range(0, window_count(frames, stride) * stride, stride)
