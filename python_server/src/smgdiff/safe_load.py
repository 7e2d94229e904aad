"""Reading torch files that may come from outside (clips, checkpoints, statistics): the one place
the project calls `torch.load`, always with weights_only=True.

A torch file is a pickle, and a pickle can name any function to call while it is read. torch's
weights-only unpickler refuses every such name but tensors and plain values, and then says to
"re-run with weights_only=False", which would run the file's code. The reason given here says
instead that the file holds code and was refused, and never suggests turning the protection off.
"""
import re
import zipfile
from contextlib import nullcontext

import torch


class UnreadableFile(Exception):
    """A file that is not a readable torch file of plain data; `reason` says why, in one line."""

    def __init__(self, path, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path, self.reason = path, reason


PICKLE_PROTOCOL_MARK = b"\x80"   # the first byte of a pickle of protocol 2 or later


def _first_line(text: str) -> str:
    return next((line.strip() for line in text.splitlines() if line.strip()), "")


def failure_reason(error: Exception) -> str:
    """One line for why torch.load(weights_only=True) failed, without torch's advice to load
    the file unprotected."""
    message = str(error)
    named = re.search(r"GLOBAL ([\w.]+)", message)
    if named or "Weights only load failed" in message:
        calls = f" (it names {named.group(1)})" if named else ""
        return f"refused: the file holds code{calls}, not only tensors and plain values; nothing in it was run"
    line = _first_line(message)
    if "weights_only" in line or "Weights only" in line:
        line = "its contents are not tensors and plain values"
    return f"not a torch file or unreadable ({type(error).__name__}: {line})"


def _not_zip_reason(path) -> str | None:
    """Why a file that is not a zip archive is refused unread, or None for a zip archive. torch.save
    has written zip archives since torch 1.6; an older file or a bare pickle could only be read by
    the unprotected unpickler."""
    try:
        if zipfile.is_zipfile(path):
            return None
        with open(path, "rb") as file:
            head = file.read(2)
    except OSError as error:
        return f"cannot be read ({error.strerror or error})"
    if head[:1] == PICKLE_PROTOCOL_MARK:
        return ("refused: the file is a bare pickle (not torch's zip format), which can hold code; it was not "
                "read. Save it again with torch.save from the program that made it")
    return "not a torch file (an empty file)" if not head else "not a torch file (torch.save writes a zip archive)"


def load_torch_file(path, allowed_globals: list | None = None):
    """torch.load(path) with weights_only=True onto the CPU; `allowed_globals` are further
    classes or functions the file may name (numpy's, for clips). Raises UnreadableFile."""
    refused = _not_zip_reason(path)
    if refused:
        raise UnreadableFile(path, refused)
    allowing = torch.serialization.safe_globals(allowed_globals) if allowed_globals else nullcontext()
    try:
        with allowing:
            return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch.load signals a bad file with many error types
        raise UnreadableFile(path, failure_reason(error)) from None
