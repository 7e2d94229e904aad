using System;
using System.Diagnostics;
using System.Threading;
using NUnit.Framework;
using SMGDiff.Core.Net;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    /// <summary>The connection against the real Python server (`smgdiff serve`), started and stopped by the tests.</summary>
    [TestFixture]
    [Category("LiveServer")]
#if UNITY_EDITOR
    // Each test starts a Python server (torch import and model load: seconds on a fast machine, a
    // minute or more on a busy one), and an EditMode [Test] runs on the editor's main thread, which
    // would freeze meanwhile. In Unity they run only when picked; CI runs them under mono.
    [Explicit("starts a real Python server per test, which blocks the editor while it loads: select LiveServerTests and Run Selected")]
#endif
    public class LiveServerTests
    {
        const double ReplySeconds = 60;

        ServerProcess server;
        ServerConnection connection;

        [SetUp]
        public void StartServer()
        {
            RepositoryPaths.RequireServer();
            server = new ServerProcess();
        }

        [TearDown]
        public void StopAll()
        {
            connection?.Dispose();
            connection?.WaitForExit(TimeSpan.FromSeconds(5));
            server?.Dispose();
        }

        void Connect(Action<ConnectionSettings> configure = null)
        {
            var settings = new ConnectionSettings
            {
                Port = server.TcpPort, Client = "smgdiff-nunit 0.1.0", Seed = 5, Feel = Json.Parse("{\"apply_frames\": 12}"),
                RetryInitialSeconds = 0.1, RetryMaxSeconds = 1.0,
            };
            configure?.Invoke(settings);
            connection = new ServerConnection(settings);
            connection.Start();
        }

        /// <summary>The next message from the server, which must be a T (replies come in request order).</summary>
        T Next<T>() where T : Message
        {
            var clock = Stopwatch.StartNew();
            Message message;
            while (!connection.TryReceive(out message))
            {
                if (clock.Elapsed.TotalSeconds > ReplySeconds) Assert.Fail("no " + typeof(T).Name + " within " + ReplySeconds + " s: " + connection.LastProblem + "\n" + server.Output);
                Thread.Sleep(2);
            }
            Assert.IsInstanceOf<T>(message, "got " + message);
            return (T)message;
        }

        static ControlMessage Dribble(int frames)
        {
            return new ControlMessage { DirectionX = 0, DirectionZ = 1, Intensity = 0.8, Skill = "dribble", Frames = frames };
        }

        [Test]
        public void AHelloTheServerRefusesStopsWithItsReasonAndAConformedOneIsAccepted()
        {
            // A preset with a field this server does not know (a newer client's) and a value out of range.
            MsgValue preset = Json.Parse("{\"bounce\": 2.0, \"hfte_bias\": 9.0}");
            Connect(settings => settings.Feel = preset);
            FakeServer.Eventually(() => connection.State == ConnectionState.Failed, "the refused hello is not retried");
            StringAssert.Contains("bad_config", connection.LastProblem);
            StringAssert.Contains("bounce", connection.LastProblem, "the server's own reason");
            connection.Dispose();

            // The same preset conformed to the server's schema (what SessionClient sends) opens a session.
            var notes = new System.Collections.Generic.List<string>();
            MsgValue conformed = SMGDiff.Core.Control.FeelSchema.Builtin.Conform(preset, notes);
            Connect(settings => settings.Feel = conformed);
            var welcome = Next<Welcome>();
            Assert.AreEqual(2.0, welcome.Feel["hfte_bias"].AsDouble(), "clamped to the top of its range");
            Assert.AreEqual(2, notes.Count);
            Assert.IsNotNull(welcome.FeelSchema, "the server describes its feel");
        }

        [Test]
        public void ASessionFromHelloToBye()
        {
            Connect(settings => settings.KeepaliveSeconds = 0.2);
            var welcome = Next<Welcome>();
            Assert.IsTrue(connection.InSession);
            Assert.AreEqual(24, welcome.JointCount);
            Assert.AreEqual(30, welcome.Fps);
            CollectionAssert.Contains(welcome.Skills, "dribble");
            Assert.AreEqual(5, welcome.Seed);
            Assert.AreEqual(12, welcome.Feel["apply_frames"].AsLong(), "hello.feel applied");

            long seq = connection.SendControl(Dribble(3));
            var frames = Next<Frames>();
            Assert.AreEqual(seq, frames.Seq);
            Assert.AreEqual(3, frames.Count);
            Assert.AreEqual(0, frames.StartFrame);
            CollectionAssert.Contains(frames.Seams, 0, "the first frame begins the first generation");
            Assert.AreEqual(1, connection.Latency.RoundTrip.Count);

            long configSeq = connection.SendConfig(Json.Parse("{\"hfte_bias\": 0.6}"));
            var configured = Next<Configured>();
            Assert.AreEqual(configSeq, configured.Seq);
            Assert.AreEqual(0.6, configured.Feel["hfte_bias"].AsDouble());
            Assert.AreEqual(12, connection.FeelChanges["apply_frames"].AsLong());
            Assert.AreEqual(0.6, connection.FeelChanges["hfte_bias"].AsDouble());

            long badSeq = connection.SendControl(new ControlMessage { Skill = "header", Frames = 1 });
            var error = Next<ServerError>();
            Assert.AreEqual(ErrorCodes.UnknownSkill, error.Code);
            Assert.AreEqual(badSeq, error.Seq);
            Assert.IsFalse(error.Fatal);

            connection.SendReset(3);
            Assert.AreEqual(3, Next<Ready>().Seed);
            connection.SendControl(Dribble(1));
            Assert.AreEqual(0, Next<Frames>().StartFrame, "a reset starts again at frame 0");

            var clock = Stopwatch.StartNew();
            while (connection.Latency.PingRoundTrip.Count == 0 && clock.Elapsed.TotalSeconds < ReplySeconds) Thread.Sleep(10);
            Assert.Greater(connection.Latency.PingRoundTrip.Count, 0, "an idle connection pings");

            connection.Close();
            Next<Bye>();
            Assert.IsTrue(connection.WaitForExit(TimeSpan.FromSeconds(10)));
            Assert.AreEqual(ConnectionState.Closed, connection.State);
        }

        [Test]
        public void ReconnectsAfterTheServerRestarts()
        {
            Connect();
            var first = Next<Welcome>();
            connection.SendControl(Dribble(2));
            Assert.AreEqual(2, Next<Frames>().Count);

            int zmqPort = server.ZmqPort, tcpPort = server.TcpPort;
            server.Dispose();
            server = null;
            var clock = Stopwatch.StartNew();
            while (connection.InSession && clock.Elapsed.TotalSeconds < ReplySeconds) Thread.Sleep(10);
            Assert.IsFalse(connection.InSession, "the connection noticed that the server went away");
            Assert.AreEqual(-1, connection.SendControl(Dribble(1)), "nothing is sent without a session");

            server = new ServerProcess(zmqPort, tcpPort);
            var second = Next<Welcome>();
            Assert.AreEqual(1, connection.Reconnects);
            Assert.IsTrue(connection.InSession);
            Assert.AreEqual(first.Seed, second.Seed, "the seed is sent again");
            Assert.AreEqual(12, second.Feel["apply_frames"].AsLong(), "the feel is sent again");
            Assert.IsFalse(second.Resumed, "a restarted server holds none of its earlier run's sessions");
            Assert.AreEqual("server_restarted", second.ResumeFailed);
            StringAssert.Contains("server_restarted", connection.LastProblem, "the client says why the player starts over");
            Assert.AreNotEqual(first.Session, second.Session);
            connection.SendControl(Dribble(1));
            Assert.AreEqual(0, Next<Frames>().StartFrame, "a new session starts at frame 0");
        }

        [Test]
        public void ADroppedConnectionResumesTheSamePlayerFromTheNextFrame()
        {
            using (var relay = new TcpRelay(server.TcpPort))
            {
                Connect(settings => settings.Port = relay.Port);
                var first = Next<Welcome>();
                Assert.IsNull(first.ResumeFailed, "no resume was asked for");
                connection.SendControl(Dribble(3));
                Assert.AreEqual(0, Next<Frames>().StartFrame);

                relay.DropAll();   // a network blip: the server keeps the session for limits.idle_timeout_s
                var second = Next<Welcome>();
                Assert.AreEqual(2, relay.Accepted, "the client came back by itself");
                Assert.AreEqual(1, connection.Reconnects);
                Assert.IsTrue(second.Resumed, "resumed: " + second.ResumeFailed + "\n" + server.Output);
                Assert.IsNull(second.ResumeFailed);
                Assert.AreEqual(first.Session, second.Session, "the same session");
                connection.SendControl(Dribble(2));
                var frames = Next<Frames>();
                Assert.AreEqual(3, frames.StartFrame, "the same player, from the frame after the last one it played");
                Assert.AreEqual(2, frames.Count);
            }
        }
    }
}
