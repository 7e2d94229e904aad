"""Training the two stages and the CM baseline: the loop, its tasks and losses, resuming, and
shipping a trained pair with its model card."""
