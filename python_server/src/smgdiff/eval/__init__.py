"""Evaluation: the paper's metrics, its baselines and ablations, in one harness.

features.py        the skill classifier whose features FID uses (`smgdiff train evaluator`)
training.py        training it, and its model card
metrics.py         the metrics, plain functions with their definitions and units
motion_matching.py the motion matching baseline (database search, inertialized transitions)
methods.py         every compared method behind the Pipeline interface
harness.py         the test conditions (true trajectories of the test players), runs and scores
recorded.py        the second protocol: every method driven through the recorded input streams
contacts.py        `smgdiff eval contacts`: contact guidance on and off, per gradient and step rule
report.py, cli.py  eval.md / eval.json; `smgdiff eval`
"""
