using System;
using System.Diagnostics;
using System.Threading;
using NUnit.Framework;
using SMGDiff.Core.Control;
using SMGDiff.Core.Net;
using SMGDiff.Core.Protocol;
using SMGDiff.Core.Session;

namespace SMGDiff.Tests
{
    /// <summary>
    /// The PlayMode smoke tests' scenarios (Tests/Runtime/PlayerSmokeTests) without the engine: the
    /// real ServerConnection and ClientSession against FakeMotionServer, ticked as SessionClient's
    /// Update ticks them. What the PlayMode tests add is only the MonoBehaviours on top.
    /// </summary>
    [TestFixture]
    public class FakeMotionServerTests
    {
        const double FrameSeconds = 1.0 / 60;
        const double WaitSeconds = 10;
        FakeMotionServer server;
        ServerConnection connection;
        ClientSession session;
        int started;

        [SetUp]
        public void Open()
        {
            server = new FakeMotionServer();
            session = new ClientSession(new ControlMappingSettings());
            started = 0;
            session.SessionStarted += _ => started++;
            connection = Connect();
        }

        [TearDown]
        public void Close()
        {
            connection.Dispose();
            connection.WaitForExit(TimeSpan.FromSeconds(5));
            server.Dispose();
            Assert.IsNull(server.Problem, "the fake server's thread");
        }

        ServerConnection Connect(MsgValue feel = null)
        {
            var opened = new ServerConnection(new ConnectionSettings
            {
                Port = server.Port, Client = "tests", Seed = 3, RetryInitialSeconds = 0.05, RetryMaxSeconds = 0.2, Feel = feel,
            });
            opened.Start();
            return opened;
        }

        /// <summary>Plays render frames with `devices` held until `until` holds; fails after 10 s.</summary>
        void PlayUntil(DeviceState devices, Func<bool> until, string what)
        {
            var clock = Stopwatch.StartNew();
            while (!until())
            {
                if (clock.Elapsed.TotalSeconds > WaitSeconds) Assert.Fail("timed out waiting until " + what);
                while (connection.TryReceive(out Message message)) session.Receive(message);
                ControlMessage control = session.Tick(devices, FrameSeconds);
                if (control != null && connection.SendControl(control) >= 0) session.Sent(control);
                Thread.Sleep(TimeSpan.FromSeconds(FrameSeconds));
            }
        }

        float PelvisZ => session.HasPose ? session.Pose.Root.Z : 0f;

        [Test]
        public void HeldInputWalksThePelvisTheWayItPoints()
        {
            PlayUntil(FakeMotionServer.ForwardHeld, () => PelvisZ > 1f, "the pelvis has walked 1 m");
            Assert.AreEqual(0.0, session.Pose.Root.X, 1e-3, "straight ahead: along +Z only");
            Assert.AreEqual(FakeMotionServer.PelvisHeight, session.Pose.Root.Y, 1e-3);
        }

        [Test]
        public void NoInputLeavesThePelvisWhereItIs()
        {
            PlayUntil(new DeviceState(), () => session.HasPose && session.Pose.Index >= 30, "a second has played");
            Assert.AreEqual(0.0, session.Pose.Root.Z, 1e-6);
        }

        [Test]
        public void ADroppedConnectionResumesTheSessionAndTheWalkGoesOn()
        {
            PlayUntil(FakeMotionServer.ForwardHeld, () => PelvisZ > 0.5f, "the pelvis has walked 0.5 m");
            server.DropConnection();
            float dropped = PelvisZ;
            PlayUntil(FakeMotionServer.ForwardHeld, () => connection.Reconnects == 1 && connection.InSession, "the connection is open again");
            PlayUntil(FakeMotionServer.ForwardHeld, () => PelvisZ > dropped + 1f, "the pelvis has walked 1 m more");
            Assert.AreEqual(1, server.Resumes, "the reconnect resumed the session");
            Assert.AreEqual(1, started, "the same player: no new session started");
        }

        [Test]
        public void EndingTheSessionSaysByeAndTheNextOneWalksFromTheStart()
        {
            PlayUntil(FakeMotionServer.ForwardHeld, () => PelvisZ > 0.5f, "the pelvis has walked 0.5 m");
            connection.Close();
            Assert.IsTrue(connection.WaitForExit(TimeSpan.FromSeconds(5)), "the connection's threads end");
            Assert.AreEqual(1, server.Byes, "the server was told");
            connection.Dispose();

            // Play pressed again: a new component, a new connection and session.
            session = new ClientSession(new ControlMappingSettings());
            connection = Connect();
            PlayUntil(FakeMotionServer.ForwardHeld, () => session.HasPose, "the new session shows a pose");
            Assert.Less(session.Pose.Root.Z, 0.5f, "a new player starts at the kick-off spot");
            PlayUntil(FakeMotionServer.ForwardHeld, () => PelvisZ > 1f, "the new player walks 1 m");
            Assert.AreEqual(0, server.Resumes);
            Assert.AreEqual(2, server.Connections);
        }
    
        [Test]
        public void APresetWithAFieldNewerThanA11ServerOpensASessionThereAndWalks()
        {
            connection.Dispose();
            connection.WaitForExit(TimeSpan.FromSeconds(5));
            server.Dispose();
            server = new FakeMotionServer("1.1");
            // As the shipped presets ask (ball_return is from protocol 1.2), sent as SessionClient sends a preset.
            var preset = new ControlFeel { BallReturn = "auto", ApplyFrames = 12 };
            connection = Connect(session.Feel.HelloFeel(preset));
            PlayUntil(FakeMotionServer.ForwardHeld, () => PelvisZ > 1f, "the pelvis has walked 1 m");
            Assert.AreEqual(1, server.Refusals, "the first hello refused, the second opened the session");
            Assert.AreEqual(1, server.Connections);
            StringAssert.Contains("ball_return", connection.FeelFallback);
            Assert.IsNull(session.Feel.Schema.Find("ball_return"), "the 1.1 server's own schema");

            // What SessionClient does at every new session and edit: the preset, as far as the server's schema goes.
            Assert.IsNull(session.Feel.ChangesFor(preset), "the server plays all it knows of the preset already");
            CollectionAssert.Contains(session.Feel.Notes, "ball_return: the server has no such feel field; not sent");
            preset.ApplyFrames = 20;
            MsgValue changes = session.Feel.ChangesFor(preset);
            Assert.AreEqual("{\"apply_frames\": 20}", Json.Write(changes));
            Assert.GreaterOrEqual(connection.SendConfig(changes), 0);
            PlayUntil(FakeMotionServer.ForwardHeld, () => session.Feel.Accepted == 1, "the edit is accepted");

            server.DropConnection();
            PlayUntil(FakeMotionServer.ForwardHeld, () => connection.Reconnects == 1 && connection.InSession, "the connection is open again");
            Assert.AreEqual(1, server.Resumes);
            Assert.AreEqual(1, server.Refusals, "no hello refused after the first");
            Assert.IsNull(session.Feel.Refusal);
        }
    }
}
