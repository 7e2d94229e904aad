using System;
using System.Collections.Generic;
using System.Globalization;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Headless
{
    /// <summary>
    /// Checks every frame the server sends against the welcome: shapes, finite values, unit
    /// rotations, weights in 0..1, joints and ball on or above the ground (within a tolerance),
    /// frame numbers without gaps. Collects what failed, in words.
    /// </summary>
    sealed class FrameChecker
    {
        const double UnitTolerance = 1e-3;
        const double WeightTolerance = 1e-5;
        const int FailuresKept = 20;

        readonly Welcome welcome;
        readonly double minHeight;
        readonly HashSet<string> offeredSkills;
        readonly List<string> failures = new List<string>();
        long nextFrame;

        public FrameChecker(Welcome welcome, double minHeight)
        {
            this.welcome = welcome;
            this.minHeight = minHeight;
            offeredSkills = new HashSet<string>(welcome.Skills);
            LowestJoint = LowestBallBottom = double.PositiveInfinity;
        }

        public int FramesChecked { get; private set; }
        public int Seams { get; private set; }
        public int FailureCount { get; private set; }
        public double LowestJoint { get; private set; }
        public double LowestBallBottom { get; private set; }
        public HashSet<string> SkillsPlayed { get; } = new HashSet<string>();
        public IReadOnlyList<string> Failures => failures;

        /// <summary>After a reset or a new session the next frame is 0 again.</summary>
        public void Restart() { nextFrame = 0; }

        public void Check(Frames frames, int requested)
        {
            string at = "reply seq " + frames.Seq + " (frames " + frames.StartFrame + "..): ";
            int n = frames.Count;
            int joints = welcome.JointCount;
            if (n != requested) Fail(at + "count " + n + ", asked for " + requested);
            if (frames.StartFrame != nextFrame) Fail(at + "start_frame " + frames.StartFrame + ", expected " + nextFrame);
            nextFrame = frames.StartFrame + n;
            if (frames.JointCount != joints) Fail(at + frames.JointCount + " joints, the welcome has " + joints);
            if (!offeredSkills.Contains(frames.Skill)) Fail(at + "skill \"" + frames.Skill + "\" is not in welcome.skills");
            SkillsPlayed.Add(frames.Skill);
            Seams += frames.Seams.Length;

            foreach (var named in new[]
            {
                Tuple.Create("root", frames.Root), Tuple.Create("rotations", frames.Rotations), Tuple.Create("joints", frames.Joints),
                Tuple.Create("ball", frames.Ball), Tuple.Create("ball_control", frames.BallControl), Tuple.Create("contacts", frames.Contacts),
            })
            {
                RequireFinite(at, named.Item1, named.Item2);
            }
            if (frames.Trajectory != null)
            {
                RequireFinite(at, "trajectory.wished", frames.Trajectory.Wished);
                RequireFinite(at, "trajectory.predicted", frames.Trajectory.Predicted);
                RequireFinite(at, "trajectory.blended", frames.Trajectory.Blended);
            }
            if (!IsFinite(frames.Timings.TickMs) || !IsFinite(frames.Timings.ModelMs)) Fail(at + "timings are not finite");

            for (int i = 0; i < n; i++)
            {
                string frame = "frame " + (frames.StartFrame + i) + ": ";
                for (int j = 0; j < frames.JointCount; j++)
                {
                    double w = frames.Rotations[i, j, 0], x = frames.Rotations[i, j, 1], y = frames.Rotations[i, j, 2], z = frames.Rotations[i, j, 3];
                    double norm = Math.Sqrt(w * w + x * x + y * y + z * z);
                    if (Math.Abs(norm - 1) > UnitTolerance) Fail(frame + welcome.JointNames[j] + " rotation has length " + Text(norm));
                    double height = frames.Joints[i, j, 1];
                    LowestJoint = Math.Min(LowestJoint, height);
                    if (height < minHeight) Fail(frame + welcome.JointNames[j] + " at height " + Text(height) + " m, below " + Text(minHeight));
                }
                double ballBottom = frames.Ball[i, 1] - welcome.BallRadius;
                LowestBallBottom = Math.Min(LowestBallBottom, ballBottom);
                if (ballBottom < minHeight) Fail(frame + "ball bottom at " + Text(ballBottom) + " m, below " + Text(minHeight));
                RequireWeight(frame + "ball_control", frames.BallControl[i]);
                for (int c = 0; c < Frames.ContactChannels; c++) RequireWeight(frame + "contacts[" + c + "]", frames.Contacts[i, c]);
            }
            FramesChecked += n;
        }

        public void Fail(string failure)
        {
            FailureCount++;
            if (failures.Count < FailuresKept) failures.Add(failure);
        }

        void RequireFinite(string at, string field, FloatArray array)
        {
            foreach (var value in array.Data)
            {
                if (!IsFinite(value))
                {
                    Fail(at + field + " holds " + value);
                    return;
                }
            }
        }

        void RequireWeight(string what, double value)
        {
            if (value < -WeightTolerance || value > 1 + WeightTolerance) Fail(what + " = " + Text(value) + ", outside 0..1");
        }

        static bool IsFinite(double value) { return !double.IsNaN(value) && !double.IsInfinity(value); }

        static string Text(double value) { return value.ToString("0.####", CultureInfo.InvariantCulture); }
    }
}
