using SMGDiff.Core.Geometry;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Core.Playback
{
    /// <summary>A `frames` message, in the server's frame, as PoseFrames in Unity's frame.</summary>
    public static class FrameConversion
    {
        public static PoseFrame[] ToUnity(Frames message)
        {
            int joints = message.JointCount;
            var result = new PoseFrame[message.Count];
            for (int n = 0; n < result.Length; n++)
            {
                var frame = new PoseFrame(joints)
                {
                    Index = (int)(message.StartFrame + n),
                    Root = Handedness.MirrorPosition(Row3(message.Root, n)),
                    Ball = Handedness.MirrorPosition(Row3(message.Ball, n)),
                    BallControl = message.BallControl[n],
                    Skill = message.Skill,
                    IsSeam = System.Array.IndexOf(message.Seams, n) >= 0,
                    IsNewBall = message.NewBalls != null && System.Array.IndexOf(message.NewBalls, n) >= 0,
                };
                for (int joint = 0; joint < joints; joint++)
                {
                    FloatArray q = message.Rotations;
                    var rotation = new Quat(q[n, joint, 0], q[n, joint, 1], q[n, joint, 2], q[n, joint, 3]);
                    frame.Rotations[joint] = Handedness.MirrorRotation(rotation);
                }
                for (int contact = 0; contact < PoseFrame.ContactCount; contact++)
                    frame.Contacts[contact] = message.Contacts[n, contact];
                result[n] = frame;
            }
            return result;
        }

        static Vec3 Row3(FloatArray rows, int n) => new Vec3(rows[n, 0], rows[n, 1], rows[n, 2]);
    }
}
