"""Data and checkpoint files from outside: a file that holds code is refused unread, with a reason
that never tells the user to turn the protection off; every torch.load in the project is
weights-only (held by a scan of the source); training lists the clips it leaves out, refuses an
empty training split and warns when there is nothing to validate on. Real files throughout."""
import ast
import json
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from smgdiff.cli import main
from smgdiff.data.soccerx import read_clip, read_tree, BrokenClip
from smgdiff.data.synth.dataset import write_dataset
from smgdiff.errors import UserError
from smgdiff.eval.features import EVALUATOR_FILE, Evaluator
from smgdiff.models.checkpoint import load_checkpoint
from smgdiff.models.pipeline import Pipeline, TRAJECTORY_FILE
from smgdiff.motion.stats import FeatureStats
from smgdiff.safe_load import load_torch_file, UnreadableFile

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted([*(ROOT / "python_server").rglob("*.py"), *(ROOT / "tests").rglob("*.py")])

pytestmark = pytest.mark.usefixtures("one_thread")


class LeavesAMarker:
    """Unpickling this calls open(marker, "w"), which creates the marker file."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return open, (self.marker, "w")


def poisoned_payload(marker: Path) -> dict:
    """What a checkpoint, an evaluator, statistics or a clip looks like, with the code inside."""
    return {"kind": "motion", "config": {}, "mean": torch.zeros(4), "std": torch.ones(4),
            "human_poses": LeavesAMarker(marker), "motion_label": "dribble", "frames": 40}


@pytest.fixture
def poisoned(tmp_path):
    """(a torch zip file with a __reduce__ payload, a bare pickle of one, the marker either would make)."""
    marker = tmp_path / "code-ran"
    zipped, bare = tmp_path / "poisoned.pt", tmp_path / "bare.pt"
    torch.save(poisoned_payload(marker), zipped)
    bare.write_bytes(pickle.dumps(poisoned_payload(marker), protocol=2))
    with pytest.raises(Exception):      # torch's own unpickler refuses it, or the check below means nothing
        torch.load(zipped, weights_only=True)
    return zipped, bare, marker


def assert_refused_as_code(message: str):
    assert "refused" in message and ("holds code" in message or "can hold code" in message), message
    assert "weights_only" not in message and "trusted source" not in message, message


def test_every_loader_refuses_a_file_that_holds_code_and_never_runs_it(poisoned, tmp_path):
    zipped, bare, marker = poisoned
    for path in (zipped, bare):
        (tmp_path / "model").mkdir(exist_ok=True)
        shutil.copy(path, tmp_path / "model" / EVALUATOR_FILE)
        shutil.copy(path, tmp_path / "model" / TRAJECTORY_FILE)
        loads = {"checkpoint": lambda: load_checkpoint(path), "statistics": lambda: FeatureStats.load(path),
                 "evaluator": lambda: Evaluator.load(tmp_path / "model"),
                 "model folder": lambda: Pipeline.load(tmp_path / "model")}
        for name, load in loads.items():
            with pytest.raises(UserError) as refused:
                load()
            assert_refused_as_code(str(refused.value))
        with pytest.raises(BrokenClip) as broken:
            read_clip(path)
        assert_refused_as_code(broken.value.reason)
    assert "(it names io.open)" in load_torch_reason(zipped), "the refusal names what the file would call"
    assert not marker.exists(), "the payload ran"


def load_torch_reason(path) -> str:
    with pytest.raises(UnreadableFile) as unreadable:
        load_torch_file(path)
    return unreadable.value.reason


def test_unreadable_files_get_a_reason_of_their_own(tmp_path):
    (tmp_path / "empty.pt").write_bytes(b"")
    (tmp_path / "text.pt").write_bytes(b"not a torch file at all")
    torch.save({"a": torch.ones(2)}, tmp_path / "good.pt")
    assert load_torch_reason(tmp_path / "empty.pt") == "not a torch file (an empty file)"
    assert "not a torch file" in load_torch_reason(tmp_path / "text.pt")
    assert "cannot be read" in load_torch_reason(tmp_path / "missing.pt")
    assert torch.equal(load_torch_file(tmp_path / "good.pt")["a"], torch.ones(2))


def test_data_check_and_serve_say_the_file_holds_code(poisoned, tmp_path, capsys):
    zipped, _, marker = poisoned
    write_dataset(tmp_path / "set", clips=2, players=2, seed=1, workers=1, progress=False)
    shutil.copy(zipped, tmp_path / "set" / "clip" / "Part1" / "poisoned.pt")
    assert main(["data", "check", str(tmp_path / "set")]) == 0
    listed = capsys.readouterr().out
    assert "broken (1):\n  clip/Part1/poisoned.pt: refused: the file holds code" in listed
    assert_refused_as_code(listed)
    (tmp_path / "model").mkdir()
    shutil.copy(zipped, tmp_path / "model" / TRAJECTORY_FILE)
    for workers in ("1", "2"):   # in this process, and in worker processes that say why to the front
        assert main(["serve", "--model", str(tmp_path / "model"), "--workers", workers]) == 2
        error = capsys.readouterr().err
        assert error.startswith("smgdiff: error: ") and "holds code" in error, error
        assert_refused_as_code(error)
    assert not marker.exists()


# -- every torch.load is weights-only: a scan of the project's source --

def unsafe_loads(source: str) -> list[str]:
    """The calls in `source` that could unpickle code: torch.load (under any name it is imported
    as) without weights_only=True, pickle/dill/joblib loads, numpy loads that allow pickles."""
    tree = ast.parse(source)
    torch_names = {"torch"} | {alias.asname or alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                               for alias in node.names if alias.name == "torch"}
    load_names = {alias.asname or alias.name for node in ast.walk(tree)
                  if isinstance(node, ast.ImportFrom) and node.module in ("torch", "torch.serialization")
                  for alias in node.names if alias.name == "load"}
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        function = ast.unparse(node.func)
        keywords = {keyword.arg: keyword.value for keyword in node.keywords}
        weights_only = keywords.get("weights_only")
        is_torch_load = function in load_names or any(function in (f"{name}.load", f"{name}.serialization.load")
                                                      for name in torch_names)
        if is_torch_load and not (isinstance(weights_only, ast.Constant) and weights_only.value is True):
            found.append(f"line {node.lineno}: {ast.unparse(node)}")
        if function.split(".")[-1] in ("load", "loads", "Unpickler") and function.split(".")[0] in ("pickle", "dill", "joblib", "cloudpickle"):
            found.append(f"line {node.lineno}: {ast.unparse(node)}")
        allow = keywords.get("allow_pickle")
        if allow is not None and not (isinstance(allow, ast.Constant) and allow.value is False):
            found.append(f"line {node.lineno}: {ast.unparse(node)}")
    return found


@pytest.mark.parametrize("snippet", [
    "import torch\ntorch.load(path)",
    "import torch\ntorch.load(path, weights_only=False)",
    "import torch as t\nt.load(path, map_location='cpu')",
    "from torch import load\nload(path)",
    "import torch\ntorch.serialization.load(path, weights_only=flag)",
    "import pickle\npickle.loads(data)",
    "import numpy as np\nnp.load(path, allow_pickle=True)",
])
def test_the_scan_finds_an_unsafe_load(snippet):
    assert unsafe_loads(snippet), snippet


def test_every_torch_load_in_the_project_is_weights_only():
    assert len(SOURCES) > 100 and ROOT / "python_server/src/smgdiff/safe_load.py" in SOURCES
    found = {str(path.relative_to(ROOT)): unsafe_loads(path.read_text()) for path in SOURCES}
    assert {path: calls for path, calls in found.items() if calls} == {}
    assert unsafe_loads("import torch\ntorch.load(path, map_location='cpu', weights_only=True)") == []


# -- training lists what it leaves out and refuses or warns on empty splits --

@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("data") / "synth"
    write_dataset(folder, clips=8, players=4, seed=1, workers=1, progress=False)
    return folder


def edited_dataset(dataset: Path, folder: Path, split=None) -> Path:
    """A copy of `dataset` with a broken, a refused and a skipped clip in it, and `split` as its
    manifest's player groups when given."""
    shutil.copytree(dataset, folder)
    part = folder / "clip" / "Part1"
    short = torch.load(next(part.glob("*.pt")), weights_only=True)
    short.update({key: short[key][:12] for key in ("human_poses", "human_trans", "soccer_pos", "soccer_ori")}, frames=12)
    torch.save(short, part / "short.pt")
    (part / "garbage.pt").write_bytes(b"not a clip")
    torch.save(poisoned_payload(folder / "code-ran"), part / "poisoned.pt")
    if split is not None:
        manifest = json.loads((folder / "manifest.json").read_text())
        manifest["split"] = split
        (folder / "manifest.json").write_text(json.dumps(manifest))
    return folder


def players(dataset: Path) -> list[str]:
    split = json.loads((dataset / "manifest.json").read_text())["split"]
    return sorted(player for group in split.values() for player in group)


TRAIN = ("--config", "tiny", "--steps", "2", "--batch-size", "8", "--val-every", "2")


def test_training_lists_the_clips_it_leaves_out(dataset, tmp_path, capsys):
    data = edited_dataset(dataset, tmp_path / "set")
    report = read_tree(data, progress=False)
    assert len(report.broken) == 2 and len(report.skipped) == 1
    assert main(["train", "trajectory", "--data", str(data), "--out", str(tmp_path / "out"), *TRAIN]) == 0
    err = capsys.readouterr().err
    assert f"{data}: 1 skipped and 2 broken files are left out of training:" in err
    assert "  clip/Part1/short.pt: too short: 12 frames" in err
    assert "  clip/Part1/garbage.pt: not a torch file" in err
    assert "  clip/Part1/poisoned.pt: refused: the file holds code" in err
    assert "WARNING" not in err
    assert not (data / "code-ran").exists()


def test_a_long_list_of_left_out_clips_is_cut_with_a_pointer_to_data_check(dataset, tmp_path):
    data = edited_dataset(dataset, tmp_path / "set")
    for index in range(25):
        (data / "clip" / "Part1" / f"garbage{index:02d}.pt").write_bytes(b"")
    lines = read_tree(data, progress=False).unusable_lines(data, limit=20)
    assert lines[0] == "skipped (1):" and lines[2] == "broken (27):"
    assert len(lines) == 2 + 1 + 20 + 1
    assert lines[-1] == f"  ... and 7 more (`smgdiff data check {data}` lists them all)"


def test_an_empty_training_split_is_refused(dataset, tmp_path, capsys):
    everyone = players(dataset)
    data = edited_dataset(dataset, tmp_path / "set", {"train": [], "validation": everyone[:2], "test": everyone[2:]})
    assert main(["train", "motion", "--data", str(data), "--out", str(tmp_path / "out"), *TRAIN]) == 2
    err = capsys.readouterr().err
    assert "smgdiff: error: the training split of" in err and "are all validation or test players'" in err
    assert not (tmp_path / "out").exists()


def test_an_empty_validation_split_is_warned_about_loudly(dataset, tmp_path, capsys):
    data = edited_dataset(dataset, tmp_path / "set", {"train": players(dataset), "validation": [], "test": []})
    assert main(["train", "trajectory", "--data", str(data), "--out", str(tmp_path / "out"), *TRAIN]) == 0
    captured = capsys.readouterr()
    assert "WARNING: nothing to validate on in" in captured.err and "it has no validation clips" in captured.err
    assert "no validation loss (no validation windows)" in captured.out
    assert load_checkpoint(tmp_path / "out" / TRAJECTORY_FILE)["meta"]["val_loss"] is None


def test_numpy_arrays_in_a_clip_still_load(tmp_path):
    """The refusal is not a blanket one: the numpy arrays Soccer-X files hold pass."""
    path = tmp_path / "np.pt"
    frames = 30
    torch.save({"human_poses": np.zeros((frames, 72), np.float64), "human_trans": np.zeros((frames, 3), np.float32),
                "soccer_pos": np.zeros((frames, 3), np.float32), "soccer_ori": np.zeros((frames, 3), np.float32),
                "motion_label": "dribble", "frames": np.int64(frames)}, path)
    assert read_clip(path).frames == frames
