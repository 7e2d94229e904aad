"""A process that times served generations for `smgdiff bench compare`, run as a script with
PYTHONPATH set to the source tree it times (this one or another checkout's), so it uses only
what every version of the package has: Engine.load, Control and Engine.step_many.

It reads one request per line on stdin, `SKILLS CALLS` (skills comma-separated, one player
each), and answers each with one JSON line: [wall, cpu] milliseconds of each of CALLS step_many calls that
play feel.apply_frames frames a player (one generation each); cpu is this process's CPU time,
which other work on a busy machine inflates far less than the wall time. The players of a request are
made and settled on first use and kept, so later rounds continue them.
"""
import json
import sys
import time

import torch

# Every player runs forward and a little to the right: a steady input, so that each call
# regenerates once, at its first frame, and no sharp change adds another.
DIRECTION = (0.3, 1.0)
INTENSITY = 0.8
SETTLE_CALLS = 4          # calls played before timing, so the ball and the feet are in play


def main(model_dir: str, threads: int) -> None:
    torch.set_num_threads(threads)
    from smgdiff.control.controller import Control, Engine
    engine = Engine.load(model_dir)
    players = {}
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        names, calls = line.split()
        if names not in players:
            skills = names.split(",")
            controllers = [engine.new_controller(seed=i) for i in range(len(skills))]
            frames = controllers[0].feel.apply_frames
            players[names] = [(c, Control(DIRECTION, INTENSITY, skill), frames) for c, skill in zip(controllers, skills)]
            for _ in range(SETTLE_CALLS):
                engine.step_many(players[names])
        times = []
        for _ in range(int(calls)):
            began, cpu = time.perf_counter(), time.process_time()
            engine.step_many(players[names])
            times.append((1000.0 * (time.perf_counter() - began), 1000.0 * (time.process_time() - cpu)))
        print(json.dumps(times), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
