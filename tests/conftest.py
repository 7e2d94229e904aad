"""Fixtures shared by the test files: a tiny built-in dataset and tiny random-weight models with
its real feature statistics, saved as a model directory that Pipeline, Engine and the server load."""
import signal
from pathlib import Path

import pytest
import torch

from server_process import ServerProcess

from smgdiff.bench.model import untrained_payloads
from smgdiff.data.soccerx import read_tree
from smgdiff.data.synth.dataset import write_dataset
from smgdiff.data.windows import WindowDataset, compute_stats
from smgdiff.models.checkpoint import save_checkpoint
from smgdiff.models.motion import MotionConfig
from smgdiff.models.pipeline import MOTION_FILE, TRAJECTORY_FILE
from smgdiff.models.trajectory import TrajectoryConfig

DEMO_MODEL = Path(__file__).resolve().parents[1] / "models" / "demo"
TINY = {"width": 32, "layers": 1, "heads": 2, "ff": 64}


@pytest.fixture(scope="module")
def one_thread():
    """One torch thread for a module: tiny models gain nothing from a second thread, and on a busy
    2-core machine a second one slows them down."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory):
    """6 clips of 3 players (seed 1)."""
    out = tmp_path_factory.mktemp("data") / "tiny"
    write_dataset(out, clips=6, players=3, seed=1, workers=1, progress=False)
    return out


@pytest.fixture(scope="session")
def tiny_clips(tiny_data):
    return {clip.name: clip for clip in read_tree(tiny_data, progress=False).clips}


@pytest.fixture(scope="session")
def tiny_payloads(tiny_clips):
    """(trajectory, motion) checkpoint payloads of tiny random models."""
    feature_stats, trajectory_stats = compute_stats(WindowDataset(list(tiny_clips.values()), stride=10))
    torch.manual_seed(0)
    return untrained_payloads(MotionConfig(**TINY), TrajectoryConfig(**TINY), feature_stats, trajectory_stats)


@pytest.fixture(scope="session")
def tiny_model_dir(tiny_payloads, tmp_path_factory):
    out = tmp_path_factory.mktemp("model")
    save_checkpoint(out / TRAJECTORY_FILE, tiny_payloads[0])
    save_checkpoint(out / MOTION_FILE, tiny_payloads[1])
    return out


@pytest.fixture(scope="module")
def demo_server(tmp_path_factory):
    """`smgdiff serve` on the shipped pair, one for each test module that asks; its log must hold
    no traceback when it stops."""
    process = ServerProcess(DEMO_MODEL, tmp_path_factory.mktemp("demo") / "serve.log")
    yield process
    log = process.stop(signal.SIGTERM)
    assert "Traceback" not in log
