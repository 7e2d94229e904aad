"""Evaluation: the paper's metrics, its baselines and ablations, in one harness.

features.py        the skill classifier whose features FID uses (`smgdiff train evaluator`)
training.py        training it, and its model card
metrics.py         the metrics, plain functions with their definitions, units and sources
fid.py             FID in a fixed whitened feature space, its resampling and real-against-real floors
ball_rules.py      `smgdiff eval ball`: the ways of playing the ball side by side (motion/ball_checks.py has
                   the physics checks: ghost touches, free-flight deviation, strikes)
intervals.py       bootstrap intervals over items and paired differences
scoring.py         every metric per item, then means with intervals and marks against SMGDiff
motion_matching.py the motion matching baseline (database search, inertialized transitions)
methods.py         every compared method behind the Pipeline interface
harness.py         the conditions (true trajectories of a split's players), runs and scores
recorded.py        the second protocol: every method driven through the recorded input streams
contacts.py        `smgdiff eval contacts`: contact guidance on and off, per gradient and step rule
report.py, cli.py  eval.md / eval.json; `smgdiff eval`
"""
