"""Issue 23, goals 4 and 6: the network passes on fixed, padded batch sizes (what keeps a compiled
path from recompiling while serving and lets CUDA graphs replay), the padding never reaching a
real row, the CUDA graph wrapper's bookkeeping (run on the CPU without a capture), and the device
plumbing of the commands."""
import logging
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from smgdiff.cli import main
from smgdiff.control.controller import Control, Engine
from smgdiff.models.batching import BATCH_SIZES, FixedShapes, cat_rows, fit_rows, map_tensors, padded_size, tensors_of
from smgdiff.models.graphs import CudaGraphs, StaticCall
from smgdiff.models.motion import MotionCondition
from smgdiff.models.pipeline import Pipeline, SkillGuidance
from smgdiff.models.trajectory import TrajectoryCondition
from smgdiff.motion.window import FUTURE, PAST
from smgdiff.skills import SKILLS
from server_process import ServerProcess

# Shots guided on the first 2 of 8 steps: the stacked batch holds the conditional rows and the
# shots' variants on those steps, the conditional rows alone on the others, so the padded
# functions see sizes that change within one generation.
SHOT_GUIDANCE = SkillGuidance(2.0, ("shoot",), 0.25)


def test_each_batch_is_padded_to_the_next_fixed_size_and_chunked_above_the_largest():
    assert [padded_size(rows) for rows in (1, 2, 3, 5, 8, 9, 17, 32)] == [1, 2, 4, 8, 8, 16, 32, 32]
    seen = []

    def runner(size, args):
        seen.append(size)
        return args[0] * 2.0 + args[1][:, None]
    wrapped = FixedShapes(lambda x, y: x * 2.0 + y[:, None], runner=runner)
    for rows in (1, 3, 7, 20, 33, 70):
        x, y = torch.randn(rows, 4), torch.randn(rows)
        seen.clear()
        with torch.no_grad():
            out = wrapped(x, y)
        assert torch.equal(out, x * 2.0 + y[:, None])
        assert set(seen) <= set(BATCH_SIZES)
        # above 32 rows: chunks of 32 and the rest padded, never one pass of 64
        assert seen == [32] * (rows // 32) + ([padded_size(rows % 32)] if rows % 32 else [])
    assert wrapped.sizes_run == {1, 4, 8, 32}


def test_padding_repeats_the_last_row_and_a_cut_copies_nothing():
    x = torch.arange(6.0).reshape(3, 2)
    padded = fit_rows(x, 4)
    assert torch.equal(padded[:3], x) and torch.equal(padded[3], x[2])
    cut = fit_rows(x, 2)
    assert cut.data_ptr() == x.data_ptr() and cut.shape == (2, 2)


def test_a_call_with_gradients_runs_the_plain_function_unpadded():
    seen = []
    wrapped = FixedShapes(lambda x: x * 3.0, runner=lambda size, args: seen.append(size))
    x = torch.randn(3, 2, requires_grad=True)
    wrapped(x).sum().backward()
    assert seen == [] and torch.equal(x.grad, torch.full((3, 2), 3.0))


def tiny_inputs(pipeline: Pipeline, rows: int, generator: torch.Generator):
    trajectory, motion = pipeline.trajectory_model.config, pipeline.denoiser.config
    skill = torch.randint(0, len(SKILLS), (rows,), generator=generator)
    noise = torch.randn(rows, FUTURE, trajectory.trajectory_dim, generator=generator)
    trajectory_condition = TrajectoryCondition.of(skill, torch.randn(rows, trajectory.waypoints, 4, generator=generator),
                                                  torch.randn(rows, PAST, 4, generator=generator))
    condition = MotionCondition.of(skill, torch.randn(rows, PAST, motion.feature_dim, generator=generator),
                                   torch.randn(rows, FUTURE, 4, generator=generator))
    x_t = torch.randn(rows, FUTURE, motion.feature_dim, generator=generator)
    return noise, trajectory_condition, condition, x_t


def test_padding_rows_never_reach_a_real_row(tiny_payloads, one_thread):
    """The three padded functions (TGM, condition encoding, denoising step) work item by item: at
    one batch size, real rows come out bit-identical whatever the padding rows hold, NaN included."""
    pipeline = Pipeline(*tiny_payloads)
    generator = torch.Generator().manual_seed(5)
    real = tiny_inputs(pipeline, 3, generator)
    nan = lambda tensor: torch.full_like(tensor, float("nan")) if tensor.is_floating_point() else tensor  # noqa: E731
    batches = [fit_rows(real, 8), cat_rows([real, tiny_inputs(pipeline, 5, generator)]),
               cat_rows([real, map_tensors(tiny_inputs(pipeline, 5, generator), nan)])]
    results = []
    for noise, trajectory_condition, condition, x_t in batches:
        with torch.no_grad():
            trajectory = pipeline.trajectory_model(noise, trajectory_condition)
            encoded = pipeline.denoiser.encode(condition)
            x0 = pipeline.denoiser(x_t, torch.full((8,), 3), encoded)
        results.append([trajectory[:3], *(tensor[:3] for tensor in tensors_of(encoded.cache)), x0[:3]])
    for other in results[1:]:
        for expected, actual in zip(results[0], other):
            assert torch.isfinite(actual).all() and torch.equal(actual, expected)


def play(engine: Engine, turns: int = 3, players: int = 5):
    """Chunks of `players` players with mixed skills (shots among them) over `turns` calls."""
    controllers = [engine.new_controller(seed=10 + i) for i in range(players)]
    chunks = []
    for turn in range(turns):
        controls = [Control((0.3 * (i - 2), 1.0), 0.8, SKILLS[(2 * i + turn) % len(SKILLS)]) for i in range(players)]
        chunks.append(engine.step_many([(c, control, 15) for c, control in zip(controllers, controls)]))
    return chunks


@pytest.fixture(scope="module")
def eager_chunks(tiny_model_dir, one_thread):
    return play(Engine.load(tiny_model_dir, skill_guidance=SHOT_GUIDANCE))


@pytest.mark.parametrize("cuda_graphs", [False, True], ids=["padded", "padded-static-buffers"])
def test_the_padded_engine_plays_the_frames_the_unpadded_one_plays(tiny_model_dir, eager_chunks, cuda_graphs):
    """The real engine (guidance, cleanup, the ball) with shots' skill guidance stacked on some
    items: padded batches (5 players padded to 8; stacked 5 + shots) give each player its frames
    from the unpadded run. Tolerance: another matrix shape may change the last float32 bits, which
    later steps carry on (as batching does in test_controller): 1e-4 m on the paths, 1e-3 m on the
    joints; measured bit-identical here. With cuda_graphs on the CPU, every call goes through the
    graph wrapper's static buffers without a capture."""
    engine = Engine.load(tiny_model_dir, execution="padded", skill_guidance=SHOT_GUIDANCE, cuda_graphs=cuda_graphs)
    assert engine.pipeline.cuda_graphs == cuda_graphs
    chunks = play(engine)
    sizes = engine.pipeline.network_denoiser.step.sizes_run
    assert 8 in sizes and sizes <= set(BATCH_SIZES)
    for expected_turn, turn in zip(eager_chunks, chunks):
        for expected, chunk in zip(expected_turn, turn):
            for name in ("wished", "predicted", "blended"):
                np.testing.assert_allclose(chunk.trajectory[name], expected.trajectory[name], atol=1e-4)
            np.testing.assert_allclose(chunk.joints, expected.joints, atol=1e-3)
            np.testing.assert_allclose(chunk.ball, expected.ball, atol=1e-3)
    if cuda_graphs:
        runner = engine.pipeline.network_denoiser.step.runner
        assert isinstance(runner, CudaGraphs) and runner.failure is None
        assert {tensors_of(static.inputs)[0].shape[0] for static in runner.calls.values()} <= set(BATCH_SIZES)


def test_after_the_warm_up_no_new_batch_size_is_ever_met(tiny_model_dir):
    """Pipeline.warm_up runs every network function at every fixed size; serving then meets only
    those (the compiled path compiles nothing more)."""
    engine = Engine.load(tiny_model_dir, execution="padded", skill_guidance=SHOT_GUIDANCE, cuda_graphs=True)
    told = []
    engine.pipeline.warm_up(lambda done, total, size, seconds: told.append((done, total, size)))
    assert told == [(i + 1, len(BATCH_SIZES), size) for i, size in enumerate(BATCH_SIZES)]
    wrappers = (engine.pipeline.trajectory_network, engine.pipeline.network_denoiser.encode,
                engine.pipeline.network_denoiser.step)
    layouts = [set(wrapper.runner.calls) for wrapper in wrappers]
    assert all(len(found) == len(BATCH_SIZES) for found in layouts)
    play(engine, turns=2, players=7)
    assert [set(wrapper.runner.calls) for wrapper in wrappers] == layouts


def test_the_graph_wrapper_copies_into_its_buffers_and_hands_out_copies():
    calls = []

    def function(x, scale):
        calls.append(x.data_ptr())
        return x * scale, x.sum(-1)
    graphs = CudaGraphs(function, "test", capture=False)
    first, second = torch.randn(4, 3), torch.randn(4, 3)
    scale = torch.full((4, 1), 2.0)
    out_first = graphs(4, (first, scale))
    out_second = graphs(4, (second, scale))
    # one layout, one set of static buffers: the function always ran on the same input buffer
    assert len(graphs.calls) == 1 and len(set(calls)) == 1 and calls[0] not in (first.data_ptr(), second.data_ptr())
    static = next(iter(graphs.calls.values()))
    assert isinstance(static, StaticCall) and static.calls == 2
    # what was handed out is a copy: the second call did not overwrite the first's output
    assert torch.equal(out_first[0], first * 2.0) and torch.equal(out_second[0], second * 2.0)
    assert out_first[0].data_ptr() != static.outputs[0].data_ptr()
    graphs(2, (first[:2], scale[:2]))
    assert len(graphs.calls) == 2


def test_a_failed_capture_is_logged_once_and_the_function_runs_eagerly(caplog):
    """A capture asked for where it cannot happen (here: no GPU) falls back to eager."""
    graphs = CudaGraphs(lambda x: x + 1.0, "tgm", capture=True)
    x = torch.randn(2, 3)
    with caplog.at_level(logging.WARNING, logger="smgdiff.models.graphs"):
        assert torch.equal(graphs(2, (x,)), x + 1.0)
        assert torch.equal(graphs(2, (x,)), x + 1.0)
        assert torch.equal(graphs(4, (torch.cat([x, x]),)), torch.cat([x, x]) + 1.0)
    warnings = [record.getMessage() for record in caplog.records]
    assert len(warnings) == 1 and "CUDA graph capture of tgm at batch 2 failed" in warnings[0]
    assert "runs eagerly" in warnings[0] and graphs.failure and not graphs.calls


@pytest.mark.parametrize("command", [["serve"], ["bench", "model"], ["bench", "server"]])
def test_asking_for_cuda_without_a_gpu_says_what_was_asked_and_found(command, tiny_model_dir, capsys, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert main([*command, "--model", str(tiny_model_dir), "--device", "cuda"]) == 2
    error = capsys.readouterr().err
    assert "--device cuda asks for a CUDA GPU" in error and torch.__version__ in error
    assert "use --device cpu" in error and "Traceback" not in error


def test_a_server_on_the_padded_path_prepares_each_batch_size_at_start_and_plays_the_eager_frames(tiny_model_dir,
                                                                                                   tmp_path):
    """Two real server processes, eager and padded: the padded one logs each fixed batch size
    as it gets ready, before it serves, and a session plays the eager one's frames (tolerance as
    in the engine test above)."""
    replies, logs = {}, {}
    for path in ("eager", "padded"):
        server = ServerProcess(tiny_model_dir, tmp_path / f"{path}.log", "--execution", path)
        try:
            with server.session("zmq", seed=3) as client:
                replies[path] = [client.control((0.2, 1.0), 0.8, skill, frames=20) for skill in ("dribble", "shoot")]
        finally:
            logs[path] = server.stop(signal.SIGTERM)
    ready = [line for line in logs["padded"].splitlines() if "ready (" in line]
    assert [line.split("batch size ")[1].split()[0] for line in ready] == [str(size) for size in BATCH_SIZES]
    assert logs["padded"].index("(6/6)") < logs["padded"].index("serving on")
    assert "ready (" not in logs["eager"]
    for eager, padded in zip(replies["eager"], replies["padded"]):
        assert padded.count == eager.count == 20
        np.testing.assert_allclose(padded.joints, eager.joints, atol=1e-3)
        np.testing.assert_allclose(padded.ball, eager.ball, atol=1e-3)


def test_the_gpu_script_rehearses_on_the_cpu(tiny_model_dir, tmp_path):
    """python_server/tools/gpu_bench.sh, the one prepared GPU run, runs its commands end to end
    (on the CPU, shortened) and leaves its figures where it says."""
    script = Path(__file__).resolve().parents[1] / "python_server" / "tools" / "gpu_bench.sh"
    out = tmp_path / "gpu"
    done = subprocess.run(["bash", str(script)], capture_output=True, text=True, timeout=1200,
                          env={**os.environ, "SMGDIFF_REHEARSAL": "1", "MODEL": str(tiny_model_dir), "OUT": str(out),
                               "PYTHON": sys.executable, "OMP_NUM_THREADS": "1"})
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert sorted(path.name for path in out.iterdir()) == ["bench-model.txt", "bench-server.txt", "gpu.txt"]
    rows = [line.split() for line in (out / "bench-model.txt").read_text().splitlines()
            if line.split() and line.split()[0] in (*SKILLS, "mixed")]
    assert [(row[0], row[2]) for row in rows] == [(name, path) for name in (*SKILLS, "mixed") for path in ("eager", "padded")]
    server = (out / "bench-server.txt").read_text()
    assert "padded execution" not in server and "eager execution on cpu" in server
    assert [line.split()[:2] for line in server.splitlines() if line.strip()[:1].isdigit()] == [["4", "eager"]]


def test_bench_server_plays_each_client_count_against_each_path_in_turn(tiny_model_dir, capsys):
    assert main(["bench", "server", "--model", str(tiny_model_dir), "--clients", "1", "2", "--seconds", "1",
                 "--execution", "eager", "padded"]) == 0
    printed = capsys.readouterr().out
    assert "eager / padded execution on cpu" in printed
    assert "server   eager: ready in" in printed and "server   padded: ready in" in printed
    rows = [line.split() for line in printed.splitlines() if line.strip()[:1].isdigit()]
    assert [row[:2] for row in rows] == [["1", "eager"], ["1", "padded"], ["2", "eager"], ["2", "padded"]]
    assert all(int(row[2]) > 0 for row in rows)
