using System.Linq;
using NUnit.Framework;
using SMGDiff.Core.Control;
using SMGDiff.Core.Geometry;
using SMGDiff.Core.Protocol;
using SMGDiff.Core.Session;

namespace SMGDiff.Tests
{
    /// <summary>The client's loop without a network: messages in, controls out, a pose to show.</summary>
    [TestFixture]
    public class ClientSessionTests
    {
        const int Joints = 2;
        ClientSession session;
        int started;

        static Welcome Welcome(bool resumed = false) => new Welcome
        {
            Version = "1.0", Session = "s1", Resumed = resumed, Fps = 30,
            JointNames = new[] { "pelvis", "spine1" }, Parents = new[] { -1, 0 },
            RestOffsets = new FloatArray(new[] { Joints, 3 }, new[] { 0f, 0f, 0f, 0f, 0.1f, 0f }),
            Skills = new[] { "dribble", "stand", "shoot" }, BallRadius = 0.11,
            Feel = new ControlFeel().ToValue(),
            Limits = new ServerLimits { MaxFramesPerControl = 45, MaxMessageBytes = 1 << 20, MaxSessions = 4, IdleTimeoutSeconds = 30 },
        };

        /// <summary>`count` frames from `start`, the root walking along the server's +X, 0.1 m a frame.</summary>
        static Frames FramesFrom(int start, int count, params int[] seams)
        {
            var root = new float[count * 3];
            var rotations = new float[count * Joints * 4];
            for (int n = 0; n < count; n++)
            {
                root[n * 3] = (start + n) * 0.1f;
                root[n * 3 + 1] = 0.9f;
                for (int joint = 0; joint < Joints; joint++) rotations[(n * Joints + joint) * 4] = 1f;
            }
            return new Frames
            {
                StartFrame = start, Count = count, Skill = "dribble",
                Root = new FloatArray(new[] { count, 3 }, root),
                Rotations = new FloatArray(new[] { count, Joints, 4 }, rotations),
                Joints = FloatArray.Zeros(count, Joints, 3),
                Ball = FloatArray.Zeros(count, 3),
                BallControl = FloatArray.Zeros(count),
                Contacts = FloatArray.Zeros(count, 6),
                Seams = seams,
                Timings = new Timings { TickMs = 3, ModelMs = 0, Batch = 1 },
            };
        }

        [SetUp]
        public void Open()
        {
            session = new ClientSession(new ControlMappingSettings()) { LeadFrames = 2 };
            started = 0;
            session.SessionStarted += _ => started++;
        }

        [Test]
        public void NothingIsSentBeforeTheWelcome()
        {
            Assert.IsNull(session.Tick(new DeviceState(), 1.0 / 60));
        }

        [Test]
        public void TheFirstControlAsksForTheLeadAndCarriesTheInput()
        {
            session.Receive(Welcome());
            Assert.AreEqual(1, started);
            ControlMessage control = session.Tick(new DeviceState { Keys = new Vec2(0f, 1f) }, 1.0 / 60);
            Assert.AreEqual(3, control.Frames, "the frame to show and two queued");
            Assert.AreEqual(1.0, control.DirectionZ, 1e-6, "forward with the camera at yaw 0 is the server's +Z");
            Assert.AreEqual("dribble", control.Skill);
            Assert.Greater(control.Intensity, 0.0);
        }

        [Test]
        public void FramesArriveAsAPoseInUnitysFrame()
        {
            session.Receive(Welcome());
            session.Sent(session.Tick(new DeviceState(), 1.0 / 60));
            session.Receive(FramesFrom(0, 3));
            Assert.IsNull(session.Tick(new DeviceState(), 0.5 / 30), "the lead is still queued: nothing to ask");
            Assert.IsTrue(session.HasPose);
            Assert.AreEqual(-0.05f, session.Pose.Root.X, 1e-5f, "halfway between frames 0 and 1, x mirrored");
            Assert.AreEqual(3.0, session.LatestTimings.TickMs);
        }

        [Test]
        public void PlayingOnAsksForOneFrameAtATime()
        {
            session.Receive(Welcome());
            session.Sent(session.Tick(new DeviceState(), 0));
            session.Receive(FramesFrom(0, 3));
            ControlMessage control = session.Tick(new DeviceState(), 1.0 / 30);
            Assert.AreEqual(1, control.Frames);
        }

        [Test]
        public void ANewBallPressRidesOnTheNextControlSentAndOnlyOnThat()
        {
            session.Receive(Welcome());
            session.Sent(session.Tick(new DeviceState(), 0));
            session.Receive(FramesFrom(0, 3));
            Assert.IsNull(session.Tick(new DeviceState { NewBall = true }, 0.2 / 30), "the lead is queued: nothing sent yet");
            ControlMessage carrying = session.Tick(new DeviceState { NewBall = true }, 1.0 / 30);
            Assert.AreEqual(true, carrying.NewBall, "the press made while nothing was sent is not lost");
            session.Sent(carrying);
            session.Receive(FramesFrom(3, 1));
            ControlMessage next = session.Tick(new DeviceState { NewBall = true }, 1.0 / 30);
            Assert.IsNull(next.NewBall, "holding the button asks once");
            Assert.IsFalse(next.ToValue().TryGet("new_ball", out _), "and the field is left out on the wire");
        }

        [Test]
        public void ANewBallFrameShowsTheBallWhereItLies()
        {
            session.Receive(Welcome());
            session.Sent(session.Tick(new DeviceState(), 0));
            Frames frames = FramesFrom(0, 4, 2);
            var ball = new float[4 * 3];
            for (int n = 0; n < 4; n++) ball[n * 3] = n < 2 ? 20f + n : 0.5f;   // far off, then a new ball at x 0.5
            frames.Ball = new FloatArray(new[] { 4, 3 }, ball);
            frames.BallControl = new FloatArray(new[] { 4 }, new[] { 0f, 0f, 0.7f, 0.7f });
            frames.NewBalls = new[] { 2 };
            session.Receive(frames);
            session.Tick(new DeviceState(), 1.5 / 30);
            Assert.AreEqual(-21f, session.Pose.Ball.X, 1e-5f, "between the old ball's last frame and the new ball: the old one");
            session.Tick(new DeviceState(), 1.0 / 30);
            Assert.AreEqual(-0.5f, session.Pose.Ball.X, 1e-5f, "the new ball where it lies, not inertialized from the old one");
        }

        [Test]
        public void ResetStartsAgainFromFrameZero()
        {
            session.Receive(Welcome());
            session.Receive(FramesFrom(0, 10));
            session.Tick(new DeviceState(), 0.2);
            session.Receive(new Ready { Seq = 4, Seed = 0 });
            Assert.IsFalse(session.HasPose);
            Assert.IsFalse(session.Buffer.HasFrames);
            session.Receive(FramesFrom(0, 3));
            session.Tick(new DeviceState(), 0);
            Assert.AreEqual(0.0f, session.Pose.Root.X, 1e-6f);
        }

        [Test]
        public void AResumedSessionKeepsItsFramesAndForgetsLostRequests()
        {
            session.Receive(Welcome());
            session.Receive(FramesFrom(0, 3));
            session.Sent(new ControlMessage { Frames = 5 });
            session.Receive(Welcome(resumed: true));
            Assert.AreEqual(1, started, "no rebuild for a resumed session");
            Assert.IsTrue(session.Buffer.HasFrames);
            Assert.AreEqual(0, session.Tick(new DeviceState(), 0)?.Frames ?? 0, "three frames queued is the lead");
        }

        [Test]
        public void ANewSessionAfterAReconnectStartsOver()
        {
            session.Receive(Welcome());
            session.Receive(FramesFrom(0, 3));
            session.Receive(Welcome(resumed: false));
            Assert.AreEqual(2, started);
            Assert.IsFalse(session.Buffer.HasFrames);
        }

        [Test]
        public void TrajectoriesAreKeptForDrawing()
        {
            session.Receive(Welcome());
            Frames frames = FramesFrom(0, 1);
            var rows = new FloatArray(new[] { 2, 4 }, new[] { 1f, 2f, 0f, 1f, 1.5f, 2.5f, 0f, 1f });
            frames.Trajectory = new Trajectories { Frame = 0, Wished = rows, Predicted = rows, Blended = rows };
            session.Receive(frames);
            Assert.AreEqual(2, session.Blended.Points.Length);
            Assert.AreEqual(-1.5f, session.Blended.Points[1].X, 1e-6f);
        }

        [Test]
        public void FeelEditsBecomeConfigChangesAgainstWhatTheServerConfirmed()
        {
            session.Receive(Welcome());
            var edited = new ControlFeel { TurnRate = 6.5 };
            MsgValue changes = session.Feel.ChangesFor(edited);
            CollectionAssert.AreEqual(new[] { "turn_rate" }, changes.Entries.Select(entry => entry.Key.AsString()).ToArray());

            session.Receive(new Configured { Seq = 2, Feel = edited.ToValue() });
            Assert.IsNull(session.Feel.ChangesFor(edited), "nothing left to send once the server confirmed it");
            Assert.AreEqual(1, session.Feel.Accepted);
        }

        [Test]
        public void ARefusedFeelChangeIsReported()
        {
            session.Receive(Welcome());
            session.Receive(new ServerError { Code = ErrorCodes.BadConfig, Text = "ControlFeel.apply_frames must be 4-30, got 2", Seq = 3, Fatal = false });
            StringAssert.Contains("apply_frames", session.Feel.Refusal);
            Assert.AreEqual(ErrorCodes.BadConfig, session.LatestError.Code);
        }
    }
}
