using System;
using SMGDiff.Core.Geometry;

namespace SMGDiff.Core.Playback
{
    /// <summary>One frame to show, in Unity's frame (already converted from the server's).</summary>
    public sealed class PoseFrame
    {
        /// <summary>Order of Contacts, as PROTOCOL.md lists them.</summary>
        public const int LeftAnkleGround = 0, RightAnkleGround = 1, LeftFootGround = 2, RightFootGround = 3,
                         LeftFootBall = 4, RightFootBall = 5, ContactCount = 6;

        /// <summary>The joint each contact channel belongs to, for drawing it where it happens.</summary>
        public static readonly string[] ContactJointNames = { "l_ankle", "r_ankle", "l_foot", "r_foot", "l_foot", "r_foot" };

        public PoseFrame(int jointCount)
        {
            Rotations = new Quat[jointCount];
            for (int joint = 0; joint < jointCount; joint++) Rotations[joint] = Quat.Identity;
            Contacts = new float[ContactCount];
        }

        /// <summary>The session frame number (fractional positions are sampled between two of these).</summary>
        public int Index;

        /// <summary>Pelvis world position.</summary>
        public Vec3 Root;

        /// <summary>Joint rotations: joint 0 in the world, every other relative to its parent.</summary>
        public readonly Quat[] Rotations;

        /// <summary>Ball centre, world.</summary>
        public Vec3 Ball;

        /// <summary>Ball control weight w_b, 0 .. 1: above 0 the model moves the ball.</summary>
        public float BallControl;

        /// <summary>Foot-ground then foot-ball contact, 0 .. 1, in the order of the constants above.</summary>
        public readonly float[] Contacts;

        public string Skill;

        /// <summary>True when a new generation begins here: the motion may not continue the last frame.</summary>
        public bool IsSeam;

        /// <summary>True where a new ball first shows (frames.new_balls): the ball is not blended from the one before.</summary>
        public bool IsNewBall;

        public int JointCount => Rotations.Length;

        public void CopyFrom(PoseFrame other)
        {
            Index = other.Index;
            Root = other.Root;
            Array.Copy(other.Rotations, Rotations, Rotations.Length);
            Ball = other.Ball;
            BallControl = other.BallControl;
            Array.Copy(other.Contacts, Contacts, ContactCount);
            Skill = other.Skill;
            IsSeam = other.IsSeam;
            IsNewBall = other.IsNewBall;
        }

        /// <summary>
        /// Writes the pose between a and b (t = 0 gives a, 1 gives b) into this frame: positions
        /// and weights lerp, rotations slerp; index, skill and seam come from a.
        /// </summary>
        public void SetBetween(PoseFrame a, PoseFrame b, float t)
        {
            Index = a.Index;
            Root = Vec3.Lerp(a.Root, b.Root, t);
            for (int joint = 0; joint < Rotations.Length; joint++)
                Rotations[joint] = Quat.Slerp(a.Rotations[joint], b.Rotations[joint], t);
            // a new ball appears at b: until then the old one shows, never one gliding between them
            Ball = b.IsNewBall ? a.Ball : Vec3.Lerp(a.Ball, b.Ball, t);
            BallControl = a.BallControl + (b.BallControl - a.BallControl) * t;
            for (int contact = 0; contact < ContactCount; contact++)
                Contacts[contact] = a.Contacts[contact] + (b.Contacts[contact] - a.Contacts[contact]) * t;
            Skill = a.Skill;
            IsSeam = a.IsSeam;
            IsNewBall = a.IsNewBall;
        }
    }
}
