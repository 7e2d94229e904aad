using System;
using NUnit.Framework;
using SMGDiff.Core.Geometry;
using SMGDiff.Core.Playback;

namespace SMGDiff.Tests
{
    [TestFixture]
    public class PlaybackBufferTests
    {
        const int Fps = 30;
        const int Joints = 3;
        const float MetresPerFrame = 0.1f;
        const float RadiansPerFrame = 0.05f;
        static readonly Vec3 Up = new Vec3(0f, 1f, 0f);

        /// <summary>A frame of steady motion: the root walks along x, joint 1 turns about y, so the
        /// true pose at any fractional frame is known exactly.</summary>
        internal static PoseFrame SteadyFrame(int index)
        {
            var frame = new PoseFrame(Joints) { Index = index, Root = new Vec3(index * MetresPerFrame, 0.9f, 0f), Skill = "dribble" };
            frame.Rotations[1] = Quat.AxisAngle(Up, index * RadiansPerFrame);
            frame.Ball = new Vec3(index * MetresPerFrame, 0.11f, 0.3f);
            return frame;
        }

        /// <summary>Answers every request at once (the server on loopback) and counts what it sent.</summary>
        sealed class InstantServer
        {
            public int NextFrame;

            public void Answer(PlaybackBuffer buffer, int count)
            {
                for (int n = 0; n < count; n++) buffer.Add(SteadyFrame(NextFrame++));
            }
        }

        static void RequestAndAnswer(PlaybackBuffer buffer, InstantServer server)
        {
            int wanted = buffer.FramesWanted(45);
            buffer.NoteRequested(wanted);
            server.Answer(buffer, wanted);
        }

        // Rendering at any rate plays the 30 fps frames on time: after t seconds the playhead is
        // at frame 30 t, and every rendered pose is the exact interpolation of the steady motion.
        [TestCase(60)]
        [TestCase(144)]
        [TestCase(24)]
        public void PlaysFramesOnTimeAtAnyRenderRate(int renderHz)
        {
            var buffer = new PlaybackBuffer(Fps, leadFrames: 2);
            var server = new InstantServer();
            var pose = new PoseFrame(Joints);
            double dt = 1.0 / renderHz;
            RequestAndAnswer(buffer, server);

            int renderFrames = renderHz * 3;
            for (int frame = 1; frame <= renderFrames; frame++)
            {
                buffer.Advance(dt);
                RequestAndAnswer(buffer, server);
                Assert.IsTrue(buffer.Sample(pose));

                double expectedPosition = frame * dt * Fps;
                Assert.AreEqual(expectedPosition, buffer.Position, 1e-6, "render frame " + frame);
                Assert.AreEqual((float)expectedPosition * MetresPerFrame, pose.Root.X, 1e-4f);
                float angle = 2f * (float)Math.Atan2(pose.Rotations[1].Y, pose.Rotations[1].W);
                Assert.AreEqual((float)expectedPosition * RadiansPerFrame, angle, 1e-4f);
                Assert.AreEqual(2.0, buffer.NewestIndex - Math.Floor(buffer.Position), "lead kept");
            }
            Assert.AreEqual(0, buffer.StarvedRenderFrames);
            Assert.AreEqual(Math.Floor(buffer.Position) + 1 + 2, server.NextFrame, "asked for the frames played plus the lead, no more");
        }

        [Test]
        public void HalfwayBetweenFramesSlerpsAndLerps()
        {
            var buffer = new PlaybackBuffer(Fps, leadFrames: 2);
            var a = SteadyFrame(0);
            var b = SteadyFrame(1);
            b.Rotations[2] = Quat.AxisAngle(new Vec3(1f, 0f, 0f), 1.2f);
            b.BallControl = 1f;
            b.Contacts[PoseFrame.LeftFootBall] = 1f;
            buffer.Add(a);
            buffer.Add(b);
            buffer.Advance(0.5 / Fps);

            var pose = new PoseFrame(Joints);
            buffer.Sample(pose);
            HandednessTests.AssertQuat(Quat.AxisAngle(new Vec3(1f, 0f, 0f), 0.6f), pose.Rotations[2]);
            Assert.AreEqual(0.05f, pose.Root.X, 1e-5f);
            Assert.AreEqual(0.5f, pose.BallControl, 1e-5f);
            Assert.AreEqual(0.5f, pose.Contacts[PoseFrame.LeftFootBall], 1e-5f);
        }

        [Test]
        public void SlerpTakesTheShortWayRound()
        {
            Quat a = Quat.AxisAngle(Up, 0.1f);
            Quat b = Quat.AxisAngle(Up, 0.3f);
            var flipped = new Quat(-b.W, -b.X, -b.Y, -b.Z);
            Assert.AreEqual(0.2f, Quat.Angle(Quat.Identity, Quat.Slerp(a, flipped, 0.5f)), 1e-4f);
        }

        [Test]
        public void ALateReplyHoldsTheLastFrameThenPlaysOnFromIt()
        {
            var buffer = new PlaybackBuffer(Fps, leadFrames: 1);
            var server = new InstantServer();
            RequestAndAnswer(buffer, server);
            double dt = 1.0 / 60;
            for (int frame = 0; frame < 10; frame++)
            {
                buffer.Advance(dt);
                buffer.NoteRequested(buffer.FramesWanted(45));
            }
            Assert.AreEqual(buffer.NewestIndex, buffer.Position, 1e-9, "waits on the newest frame, does not run ahead");
            Assert.Greater(buffer.StarvedRenderFrames, 0);

            double waitingAt = buffer.Position;
            server.Answer(buffer, 5);
            buffer.Advance(dt);
            Assert.AreEqual(waitingAt + dt * Fps, buffer.Position, 1e-9, "plays on from where it waited, without a skip");
        }

        [Test]
        public void AsksForTheLeadFirstAndNeverMoreThanTheServerAllows()
        {
            var buffer = new PlaybackBuffer(Fps, leadFrames: 3);
            Assert.AreEqual(4, buffer.FramesWanted(45), "the frame to show plus three queued");
            Assert.AreEqual(2, buffer.FramesWanted(2));
            buffer.NoteRequested(4);
            Assert.AreEqual(0, buffer.FramesWanted(45), "frames on their way count");
            buffer.ForgetRequests();
            Assert.AreEqual(4, buffer.FramesWanted(45), "a lost connection's requests are asked again");
        }

        [Test]
        public void FramesAlreadyHeldAreIgnored()
        {
            var buffer = new PlaybackBuffer(Fps, leadFrames: 2);
            buffer.Add(SteadyFrame(0));
            buffer.Add(SteadyFrame(1));
            var duplicate = SteadyFrame(1);
            duplicate.Root = new Vec3(99f, 0f, 0f);
            buffer.Add(duplicate);
            buffer.Advance(1.0 / Fps);
            var pose = new PoseFrame(Joints);
            buffer.Sample(pose);
            Assert.AreEqual(MetresPerFrame, pose.Root.X, 1e-6f);
        }

        [Test]
        public void AFrameThatDoesNotFollowRestartsPlaybackThere()
        {
            var buffer = new PlaybackBuffer(Fps, leadFrames: 2);
            for (int index = 40; index < 44; index++) buffer.Add(SteadyFrame(index));
            buffer.Advance(1.0 / Fps);
            buffer.Add(SteadyFrame(0));
            Assert.AreEqual(0.0, buffer.Position, "a reset session starts again at frame 0");
            Assert.AreEqual(0, buffer.NewestIndex);
        }

        [Test]
        public void NothingToShowBeforeTheFirstFrame()
        {
            var buffer = new PlaybackBuffer(Fps, leadFrames: 2);
            buffer.Advance(0.1);
            Assert.IsFalse(buffer.Sample(new PoseFrame(Joints)));
            Assert.AreEqual(0, buffer.StarvedRenderFrames, "waiting for the first frame is not a late frame");
        }

        [Test]
        public void FramesBehindThePlayheadAreDropped()
        {
            var buffer = new PlaybackBuffer(Fps, leadFrames: 2);
            var server = new InstantServer();
            RequestAndAnswer(buffer, server);
            for (int frame = 0; frame < 300; frame++)
            {
                buffer.Advance(1.0 / 60);
                RequestAndAnswer(buffer, server);
            }
            Assert.AreEqual(3, buffer.QueuedFrames, "the frame on screen and the two queued");
        }
    }
}
