using System;
using System.Collections.Generic;
using NUnit.Framework;
using SMGDiff.Core.Geometry;
using SMGDiff.Core.Playback;

namespace SMGDiff.Tests
{
    [TestFixture]
    public class InertializerTests
    {
        const int Fps = 30;
        const double Halflife = 0.2;
        const int HalflifeFrames = 6;
        const float RootJump = 0.5f;
        const float TurnJump = 0.4f;
        static readonly Vec3 Up = new Vec3(0f, 1f, 0f);

        /// <summary>Steady motion; from each seam on, the "new generation" is the same motion shifted by a jump.</summary>
        static PoseFrame Raw(int index, params int[] seams)
        {
            PoseFrame frame = PlaybackBufferTests.SteadyFrame(index);
            int generations = 0;
            foreach (int seam in seams) if (index >= seam) generations++;
            frame.Root += new Vec3(RootJump * generations, 0f, 0f);
            frame.Ball += new Vec3(0f, 0f, 0.3f * generations);
            frame.Rotations[1] = Quat.AxisAngle(Up, index * 0.05f + TurnJump * generations);
            frame.IsSeam = Array.IndexOf(seams, index) >= 0;
            frame.BallControl = 1f;  // the model has the ball
            return frame;
        }

        /// <summary>The root at 3 m/s along x, then from `seam` on a new generation at 6 m/s from the same place (no position jump).</summary>
        static PoseFrame SpeedChange(int index, int seam, float ballControl = 1f)
        {
            var frame = new PoseFrame(3) { Index = index, Skill = "dribble", BallControl = ballControl, IsSeam = index == seam };
            float x = index <= seam ? index * 0.1f : seam * 0.1f + (index - seam) * 0.2f;
            frame.Root = new Vec3(x, 0.9f, 0f);
            frame.Ball = new Vec3(x + 0.3f, 0.11f, 0f);
            float angle = index <= seam ? index * 0.02f : seam * 0.02f + (index - seam) * 0.08f;
            frame.Rotations[1] = Quat.AxisAngle(Up, angle);
            return frame;
        }

        static List<PoseFrame> Shown(Inertializer inertializer, int count, params int[] seams)
        {
            var shown = new List<PoseFrame>();
            for (int index = 0; index < count; index++)
            {
                PoseFrame frame = Raw(index, seams);
                inertializer.Process(frame);
                shown.Add(frame);
            }
            return shown;
        }

        static Inertializer Create(double halflife = Halflife) => new Inertializer(Fps, 3, halflife);

        [Test]
        public void NoJumpAtTheSeam()
        {
            List<PoseFrame> shown = Shown(Create(), 30, 10);
            float stepBefore = shown[9].Root.X - shown[8].Root.X;
            Assert.AreEqual(stepBefore, shown[10].Root.X - shown[9].Root.X, 1e-5f, "the seam frame carries the old motion on");
            Assert.AreEqual(Quat.Angle(shown[8].Rotations[1], shown[9].Rotations[1]),
                            Quat.Angle(shown[9].Rotations[1], shown[10].Rotations[1]), 1e-4f);
            Assert.AreEqual(shown[9].Ball.Z, shown[10].Ball.Z, 1e-5f, "the ball too");
            for (int index = 1; index < shown.Count; index++)
                Assert.Less(Math.Abs(shown[index].Root.X - shown[index - 1].Root.X), 0.16f,
                            "frame " + index + ": the raw jump of 0.6 m is spread out");
        }

        [Test]
        public void TheVelocityIsCarriedAcrossASeam()
        {
            const int seam = 10;
            Inertializer inertializer = Create();
            var shown = new List<PoseFrame>();
            for (int index = 0; index < 60; index++)
            {
                PoseFrame frame = SpeedChange(index, seam);
                inertializer.Process(frame);
                shown.Add(frame);
            }
            // Raw, the step jumps from 0.1 to 0.2 m a frame at the seam; with the position offset
            // alone (zero velocity at release) the whole jump lands on the frame after the seam.
            // Carried, the steps grow towards the new one a fraction at a time (the spring's
            // steepest frame takes about 37% at this halflife).
            const float rawJump = 0.1f;
            float largestChange = 0f, largestTurnChange = 0f;
            for (int index = 2; index < shown.Count; index++)
            {
                float step = shown[index].Root.X - shown[index - 1].Root.X, before = shown[index - 1].Root.X - shown[index - 2].Root.X;
                largestChange = Math.Max(largestChange, Math.Abs(step - before));
                float turn = Quat.Angle(shown[index - 1].Rotations[1], shown[index].Rotations[1]);
                float turnBefore = Quat.Angle(shown[index - 2].Rotations[1], shown[index - 1].Rotations[1]);
                largestTurnChange = Math.Max(largestTurnChange, Math.Abs(turn - turnBefore));
            }
            Assert.Less(largestChange, 0.4f * rawJump, "the speed eases from 3 to 6 m/s instead of jumping");
            Assert.Less(largestTurnChange, 0.4f * 0.06f, "the turning speed too");
            Assert.AreEqual(0.1f, shown[seam + 1].Root.X - shown[seam].Root.X, 0.035f, "just after the seam it still moves near the old speed");
            HandednessTests.AssertVec(SpeedChange(59, seam).Root, shown[59].Root, 1e-3f);
        }

        [Test]
        public void AFreeBallIsNotOffset()
        {
            const int seam = 10;
            Inertializer inertializer = Create();
            for (int index = 0; index < 30; index++)
            {
                PoseFrame frame = SpeedChange(index, seam, ballControl: 0f);
                inertializer.Process(frame);
                HandednessTests.AssertVec(SpeedChange(index, seam).Ball, frame.Ball, 0f);
                if (index == seam + 1) Assert.AreNotEqual(SpeedChange(index, seam).Root.X, frame.Root.X, "the body is still inertialized");
            }
        }

        [Test]
        public void TheOffsetHalvesEveryHalflifeFromRest()
        {
            List<PoseFrame> shown = Shown(Create(), 40, 10);
            for (int index = 10; index < 40; index++)
            {
                float remaining = (float)Inertializer.RemainingShare((index - 10) / (double)Fps, Halflife);
                Assert.AreEqual(-RootJump * remaining, shown[index].Root.X - Raw(index, 10).Root.X, 1e-5f, "frame " + index);
                Assert.AreEqual(TurnJump * remaining, Quat.Angle(shown[index].Rotations[1], Raw(index, 10).Rotations[1]), 1e-3f);
            }
            Assert.AreEqual(-RootJump / 2, shown[10 + HalflifeFrames].Root.X - Raw(10 + HalflifeFrames, 10).Root.X, 1e-5f);
        }

        [Test]
        public void RemainingShareIsACriticallyDampedDecay()
        {
            Assert.AreEqual(1.0, Inertializer.RemainingShare(0, Halflife), 1e-12);
            Assert.AreEqual(0.5, Inertializer.RemainingShare(Halflife, Halflife), 1e-9);
            Assert.AreEqual(0.0, (Inertializer.RemainingShare(1e-6, Halflife) - 1) / 1e-6, 1e-3, "starts at rest");
            double previous = 1;
            for (double t = 0.01; t < 2; t += 0.01)
            {
                double share = Inertializer.RemainingShare(t, Halflife);
                Assert.That(share, Is.InRange(0.0, previous), "never overshoots, never comes back");
                previous = share;
            }
            Assert.Less(previous, 1e-5);
        }

        [Test]
        public void ALongerHalflifeDecaysSlower()
        {
            List<PoseFrame> quick = Shown(Create(0.1), 20, 10);
            List<PoseFrame> slow = Shown(Create(0.4), 20, 10);
            float quickLeft = Math.Abs(quick[15].Root.X - Raw(15, 10).Root.X);
            float slowLeft = Math.Abs(slow[15].Root.X - Raw(15, 10).Root.X);
            Assert.Greater(slowLeft, quickLeft);
        }

        [Test]
        public void ASecondSeamStartsFromWhatIsShown()
        {
            List<PoseFrame> shown = Shown(Create(), 30, 10, 13);
            float stepBefore = shown[12].Root.X - shown[11].Root.X;
            Assert.AreEqual(stepBefore, shown[13].Root.X - shown[12].Root.X, 1e-5f);
        }

        [Test]
        public void FramesWithoutSeamsPassUnchanged()
        {
            List<PoseFrame> shown = Shown(Create(), 20);
            for (int index = 0; index < 20; index++)
                HandednessTests.AssertVec(Raw(index).Root, shown[index].Root, 0f);
        }

        [Test]
        public void AZeroHalflifeSwitchesItOff()
        {
            List<PoseFrame> shown = Shown(Create(0), 20, 10);
            HandednessTests.AssertVec(Raw(10, 10).Root, shown[10].Root, 0f);
        }

        [Test]
        public void AGapForgetsTheHistory()
        {
            Inertializer inertializer = Create();
            for (int index = 0; index < 10; index++) inertializer.Process(Raw(index));
            PoseFrame afterGap = Raw(20, 20);
            inertializer.Process(afterGap);
            HandednessTests.AssertVec(Raw(20, 20).Root, afterGap.Root, 0f);
        }

        // The same seam seen through the playback buffer at 144 Hz: no rendered step is much
        // larger than the steady motion's own step.
        [Test]
        public void RenderedMotionStaysSmoothThroughASeam()
        {
            Inertializer inertializer = Create();
            var buffer = new PlaybackBuffer(Fps, leadFrames: 2);
            var pose = new PoseFrame(3);
            int next = 0;
            float previousX = float.NaN, largestStep = 0f;
            const double dt = 1.0 / 144;
            for (int render = 0; render < 144; render++)
            {
                int wanted = buffer.FramesWanted(45);
                for (int n = 0; n < wanted; n++)
                {
                    PoseFrame frame = Raw(next++, 12);
                    inertializer.Process(frame);
                    buffer.Add(frame);
                }
                buffer.Advance(dt);
                buffer.Sample(pose);
                if (!float.IsNaN(previousX)) largestStep = Math.Max(largestStep, Math.Abs(pose.Root.X - previousX));
                previousX = pose.Root.X;
            }
            float steadyStep = (float)(0.1 * Fps * dt);
            Assert.Less(largestStep, steadyStep * 2f, "without inertialization the seam step is six times the steady one");
        }
    }
}
