"""Play the same scripted sessions on a model and keep every frame, to show that a speed change
plays exactly what it played before (python_server/docs/performance.md, "What changed").

    python python_server/tools/same_frames.py record out/before.npz        # on the old tree
    python python_server/tools/same_frames.py record out/after.npz         # on the new one
    python python_server/tools/same_frames.py compare out/before.npz out/after.npz

`record` plays a fixed script of skills (dribbles, tricks, shots with a ball left to roll, stands,
off-the-ball moves, celebrations) for each seed alone and for a batch of four players through
`Engine.step_many`, on one torch thread, and writes every chunk's arrays. `compare` says how many
arrays differ bit for bit and by how much at most; it exits 1 when any does.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

SCRIPT = [("dribble", (0.0, 1.0), 0.7, 60), ("trick", (0.5, 0.8), 0.6, 30), ("dribble", (-0.7, 0.7), 0.9, 45),
          ("shoot", (0.0, 1.0), 0.8, 45), ("stand", (0.0, 0.0), 0.0, 120), ("move", (1.0, 0.0), 0.8, 45),
          ("dribble", (0.0, -1.0), 0.5, 60), ("celebrate", (0.0, 0.0), 0.0, 30), ("shoot", (0.3, 1.0), 1.0, 45),
          ("stand", (0.0, 0.0), 0.0, 150), ("shoot", (0.0, 1.0), 1.0, 90), ("stand", (0.0, 0.0), 0.0, 60),
          ("dribble", (0.0, 1.0), 0.3, 30), ("shoot", (0.0, 1.0), 0.6, 90), ("trick", (0.0, 1.0), 0.5, 60)]
ARRAYS = ("root", "rotations", "joints", "ball", "ball_control", "contacts")
BATCH = 4


def record(model: Path, seeds: int, out=print) -> dict:
    import torch
    from smgdiff.control.controller import Control, Engine
    torch.set_num_threads(1)
    engine = Engine.load(model)
    arrays = {}
    for seed in range(seeds):
        controller = engine.new_controller(seed=seed)
        for turn, (skill, direction, intensity, frames) in enumerate(SCRIPT):
            chunk = controller.step(Control(direction, intensity, skill), frames)
            for name in ARRAYS:
                arrays[f"seed{seed}/{turn}/{name}"] = getattr(chunk, name)
            arrays[f"seed{seed}/{turn}/new_balls"] = np.array(chunk.new_balls)
        out(f"seed {seed}: {len(SCRIPT)} controls played")
    controllers = [engine.new_controller(seed=seed) for seed in range(BATCH)]
    for turn, (skill, direction, intensity, frames) in enumerate(SCRIPT):
        chunks = engine.step_many([(controller, Control(direction, 0.5 + 0.1 * k, skill), frames)
                                   for k, controller in enumerate(controllers)])
        for k, chunk in enumerate(chunks):
            for name in ARRAYS:
                arrays[f"batch{k}/{turn}/{name}"] = getattr(chunk, name)
    out(f"a batch of {BATCH}: {len(SCRIPT)} controls played")
    return arrays


def compare(before: dict, after: dict) -> list[str]:
    """Lines naming each array that is missing on one side or differs, with its largest difference."""
    lines = [f"{name}: only in {'the first' if name in before else 'the second'}"
             for name in sorted(set(before) ^ set(after))]
    for name in sorted(set(before) & set(after)):
        a, b = np.asarray(before[name]), np.asarray(after[name])
        if a.shape != b.shape:
            lines.append(f"{name}: shape {a.shape} against {b.shape}")
        elif not np.array_equal(a, b, equal_nan=True):
            lines.append(f"{name}: differs by up to {np.nanmax(np.abs(a.astype(np.float64) - b)):.3g}")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split("\n\n", 1)[1])
    commands = parser.add_subparsers(dest="command", required=True)
    recording = commands.add_parser("record", help="play the script and write every chunk's arrays")
    recording.add_argument("out", type=Path, help="the .npz to write")
    recording.add_argument("--model", type=Path, default=Path("models/demo"), help="model folder (default models/demo)")
    recording.add_argument("--seeds", type=int, default=5, help="players played alone, seeds 0.. (default 5)")
    comparing = commands.add_parser("compare", help="say which arrays of two recordings differ")
    comparing.add_argument("before", type=Path)
    comparing.add_argument("after", type=Path)
    args = parser.parse_args(argv)
    if args.command == "record":
        if not (args.model / "motion.pt").is_file():
            parser.error(f"{args.model} holds no motion.pt: name a model folder with --model")
        arrays = record(args.model, args.seeds)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        with open(args.out, "wb") as file:   # np.savez would add .npz to a name without it
            np.savez(file, **arrays)
        print(f"{len(arrays)} arrays written to {args.out}")
        return 0
    for path in (args.before, args.after):
        if not path.is_file():
            parser.error(f"{path} does not exist: make it with `same_frames.py record {path}`")
    before, after = (dict(np.load(path)) for path in (args.before, args.after))
    lines = compare(before, after)
    for line in lines[:20]:
        print(line)
    print(f"{len(set(before) | set(after))} arrays, {len(lines)} differ" + ("" if lines else ": the same frames, bit for bit"))
    return 1 if lines else 0


if __name__ == "__main__":
    sys.exit(main())
