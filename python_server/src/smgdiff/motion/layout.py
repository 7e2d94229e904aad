"""The 160-dim per-frame feature vector. These slices are the only place its rows are named."""
from ..skeleton import NUM_JOINTS


class Slices:
    ROOT_POS = slice(0, 3)                      # pelvis position, metres
    ROTATIONS = slice(3, 3 + NUM_JOINTS * 6)    # 24 local joint rotations, 6D (joint 0 = global)
    BALL_REL = slice(147, 150)                  # (ball - pelvis) * ball_control_weight, metres
    BALL_VEL = slice(150, 153)                  # ball velocity, m/s, unweighted
    BALL_WEIGHT = slice(153, 154)               # ball control weight w_b in [0, 1]
    FOOT_GROUND = slice(154, 158)               # l_ankle, r_ankle, l_foot, r_foot on the ground
    FOOT_BALL = slice(158, 160)                 # left foot, right foot touching the ball
    CONTACTS = slice(154, 160)                  # both contact groups; binary labels


FEATURE_DIM = 160
# The rows that describe the ball: relative ball, its velocity, w_b and the foot-ball labels.
BALL_ROWS = [*range(Slices.BALL_REL.start, Slices.BALL_WEIGHT.stop), *range(Slices.FOOT_BALL.start, FEATURE_DIM)]
assert Slices.ROTATIONS.stop == Slices.BALL_REL.start and Slices.FOOT_BALL.stop == FEATURE_DIM
