using System;
using System.IO;
using System.Linq;
using System.Threading;
using NUnit.Framework;
using SMGDiff.Core.Net;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    /// <summary>The connection against a scripted server: handshake, session facts re-sent on reconnect, keepalive, errors.</summary>
    [TestFixture]
    public class ServerConnectionTests
    {
        FakeServer server;
        ServerConnection connection;

        [SetUp]
        public void StartServer() { server = new FakeServer(); }

        [TearDown]
        public void StopAll()
        {
            connection?.Dispose();
            connection?.WaitForExit(TimeSpan.FromSeconds(5));
            server.Dispose();
        }

        ServerConnection Connect(Action<ConnectionSettings> configure = null)
        {
            var settings = new ConnectionSettings
            {
                Port = server.Port, Client = "tests", Seed = 7, Feel = Json.Parse("{\"apply_frames\": 12}"),
                KeepaliveSeconds = 30, RetryInitialSeconds = 0.05, RetryMaxSeconds = 0.2,
            };
            configure?.Invoke(settings);
            connection = new ServerConnection(settings);
            connection.Start();
            return connection;
        }

        FakePeer Open(string session = "s-1", long seed = 7)
        {
            var peer = server.Accept();
            peer.Receive<Hello>();
            peer.Send(FakeServer.Welcome(session, seed));
            FakeServer.Eventually(() => connection.InSession, "the session is open");
            return peer;
        }

        [Test]
        public void NothingIsSentWithoutASession()
        {
            connection = new ServerConnection(new ConnectionSettings { Port = server.Port });
            Assert.AreEqual(-1, connection.SendControl(new ControlMessage { Skill = "stand" }));
            Assert.AreEqual(ConnectionState.NotStarted, connection.State);
        }

        [Test]
        public void HelloCarriesTheSettingsAndWelcomeOpensTheSession()
        {
            Connect();
            using (var peer = server.Accept())
            {
                var hello = peer.Receive<Hello>();
                Assert.AreEqual(ProtocolVersion.Current, hello.Version);
                Assert.AreEqual("tests", hello.Client);
                Assert.AreEqual(7, hello.Seed);
                Assert.AreEqual("{\"apply_frames\": 12}", Json.Write(hello.Feel));
                Assert.IsNull(hello.Resume);
                Assert.AreEqual(ConnectionState.Handshaking, connection.State);
                peer.Send(FakeServer.Welcome("s-1", 7));
                Message message = null;
                FakeServer.Eventually(() => connection.TryReceive(out message), "the welcome is delivered");
                Assert.IsTrue(connection.InSession, "the session is open before its welcome is delivered");
                Assert.AreEqual("s-1", ((Welcome)message).Session);
                Assert.AreEqual(1, connection.Welcome.JointCount);
            }
        }

        [Test]
        public void ControlsAreNumberedAndTimedAndTheirRoundTripMeasured()
        {
            Connect();
            using (var peer = Open())
            {
                var input = new ControlMessage { DirectionX = 1, DirectionZ = 0, Intensity = 0.5, Skill = "dribble", Frames = 0 };
                long first = connection.SendControl(input);
                long second = connection.SendControl(input);
                Assert.AreEqual(first + 1, second);
                var sent = peer.Receive<ControlMessage>();
                Assert.AreEqual(first, sent.Seq);
                Assert.That(sent.Time, Is.InRange(0.0, connection.Now));
                Assert.AreEqual(0, input.Seq, "the caller's message is left as it was");
                peer.Send(EmptyFrames(sent.Seq, sent.Time));
                FakeServer.Eventually(() => connection.Latency.RoundTrip.Count == 1, "the reply is timed");
                connection.TryReceive(out _);
                Assert.IsTrue(connection.TryReceive(out var reply));
                Assert.AreEqual(first, ((Frames)reply).Seq);
            }
        }

        [Test]
        public void AReconnectResendsSessionSeedAndAcceptedFeel()
        {
            Connect();
            var peer = Open("s-1", 7);
            long accepted = connection.SendConfig(Json.Parse("{\"speeds\": {\"move\": [1.5, 7.5]}}"));
            long refused = connection.SendConfig(Json.Parse("{\"no_such_field\": 1}"));
            long reset = connection.SendReset(9);
            Assert.AreEqual(accepted, peer.Receive<Config>().Seq);
            peer.Send(new Configured { Seq = accepted, Feel = Json.Parse("{\"apply_frames\": 12, \"speeds\": {\"move\": [1.5, 7.5]}}") });
            Assert.AreEqual(refused, peer.Receive<Config>().Seq);
            peer.Send(new ServerError { Code = ErrorCodes.BadConfig, Text = "no such field", Seq = refused, Fatal = false });
            Assert.AreEqual(9, peer.Receive<Reset>().Seed);
            peer.Send(new Ready { Seq = reset, Seed = 9 });
            FakeServer.Eventually(() => connection.Seed == 9, "the reset's seed is kept");
            peer.Dispose();

            using (var again = server.Accept())
            {
                var hello = again.Receive<Hello>();
                Assert.AreEqual("s-1", hello.Resume);
                Assert.AreEqual(9, hello.Seed);
                Assert.AreEqual("{\"apply_frames\": 12, \"speeds\": {\"move\": [1.5, 7.5]}}", Json.Write(hello.Feel));
                again.Send(FakeServer.Welcome("s-1", 9, resumed: true));
                FakeServer.Eventually(() => connection.InSession, "the session is open again");
                Assert.AreEqual(1, connection.Reconnects);
                Assert.IsTrue(connection.Welcome.Resumed);
            }
        }

        [Test]
        public void ASilentServerIsLeftAndTriedAgain()
        {
            Connect(settings =>
            {
                settings.KeepaliveSeconds = 0.05;
                settings.SilenceTimeoutSeconds = 0.5;
            });
            using (var peer = Open())
            {
                peer.Receive<Ping>();
                using (var again = server.Accept())
                {
                    Assert.AreEqual("s-1", again.Receive<Hello>().Resume);
                    StringAssert.Contains("nothing from", connection.LastProblem);
                }
            }
        }

        [TestCase(ErrorCodes.BadConfig, "hello.feel names unknown ControlFeel fields ['bounce']")]
        [TestCase(ErrorCodes.BadMessage, "hello.client must be at most 128 bytes")]
        [TestCase(ErrorCodes.Unauthorized, "hello.token is missing or wrong")]
        [TestCase(ErrorCodes.VersionMismatch, "client speaks 1.0, this server 2.0")]
        public void ARefusedHelloStopsWithTheServersReason(string code, string reason)
        {
            Connect();
            using (var peer = server.Accept())
            {
                peer.Receive<Hello>();
                // Non-fatal on the server's side (the connection stays open), but the same hello would get the same answer.
                peer.Send(new ServerError { Code = code, Text = reason, Fatal = code == ErrorCodes.Unauthorized || code == ErrorCodes.VersionMismatch });
                FakeServer.Eventually(() => connection.State == ConnectionState.Failed, "the connection gives up");
                StringAssert.Contains(code, connection.LastProblem);
                StringAssert.Contains(reason, connection.LastProblem, "the server's own words");
                Thread.Sleep(300);
                Assert.IsFalse(server.HasPendingConnection, "the same hello is not sent again");
            }
        }

        const string NewerFeel = "{\"apply_frames\": 12, \"ball_return\": \"auto\", \"ball_return_delay\": 2.0}";

        [Test]
        public void AHelloRefusedForItsFeelIsAskedOnceMoreWithoutTheFieldsNewerThanProtocol10()
        {
            Connect(settings => settings.Feel = Json.Parse(NewerFeel));
            var peer = server.Accept();
            Assert.AreEqual(NewerFeel, Json.Write(peer.Receive<Hello>().Feel));
            // A 1.1 server: it does not know ball_return (1.2) and opens no session, the connection stays.
            peer.Send(new ServerError { Code = ErrorCodes.BadConfig, Text = "hello.feel names unknown ControlFeel fields ['ball_return', 'ball_return_delay']", Fatal = false });
            Assert.AreEqual("{\"apply_frames\": 12}", Json.Write(peer.Receive<Hello>().Feel), "the same connection, the fields from 1.0 only");
            Welcome welcome = FakeServer.Welcome("s-1", 7);
            welcome.Version = "1.1";
            peer.Send(welcome);
            FakeServer.Eventually(() => connection.InSession, "the session is open");
            StringAssert.Contains("protocol 1.1", connection.FeelFallback);
            StringAssert.Contains("ball_return, ball_return_delay", connection.FeelFallback);
            Assert.AreEqual("{\"apply_frames\": 12}", Json.Write(connection.FeelChanges), "what a recording's header says the session plays");
            Assert.IsTrue(connection.TryReceive(out Message first) && first is Welcome, "the refusal it answered is not delivered as the session's error");
            Assert.IsFalse(server.HasPendingConnection, "no new connection for it");
            peer.Dispose();

            using (var again = server.Accept())
            {
                var hello = again.Receive<Hello>();
                Assert.AreEqual("s-1", hello.Resume);
                Assert.AreEqual("{\"apply_frames\": 12}", Json.Write(hello.Feel), "a reconnect is not refused again");
            }
        }

        [Test]
        public void AHelloRefusedAgainWithoutTheNewerFieldsStops()
        {
            Connect(settings => settings.Feel = Json.Parse(NewerFeel));
            using (var peer = server.Accept())
            {
                peer.Receive<Hello>();
                peer.Send(new ServerError { Code = ErrorCodes.BadConfig, Text = "hello.feel names unknown ControlFeel fields ['ball_return']", Fatal = false });
                peer.Receive<Hello>();
                peer.Send(new ServerError { Code = ErrorCodes.BadConfig, Text = "hello.feel.apply_frames must be 4-30 frames, got 12", Fatal = false });
                FakeServer.Eventually(() => connection.State == ConnectionState.Failed, "the connection gives up");
                StringAssert.Contains("must be 4-30 frames", connection.LastProblem, "the second refusal's words");
                Assert.IsNull(connection.FeelFallback);
                Assert.IsTrue(connection.TryReceive(out Message refusal) && refusal is ServerError, "the refusal is delivered");
                Thread.Sleep(300);
                Assert.IsFalse(server.HasPendingConnection, "not asked a third time");
            }
        }

        [TestCase(ErrorCodes.ServerFull, "all 4 sessions are in use; try again later", true)]
        [TestCase(ErrorCodes.RateLimited, "too many wrong tokens from 127.0.0.1: wait 2.0 s", false)]
        public void AFullOrThrottlingServerIsAskedAgain(string code, string reason, bool fatal)
        {
            Connect();
            using (var peer = server.Accept())
            {
                peer.Receive<Hello>();
                peer.Send(new ServerError { Code = code, Text = reason, Fatal = fatal });
                // A session may free up, a throttle runs out (the hello was not looked at): the
                // client asks again after its backoff and gets in.
                using (Open()) Assert.AreEqual(ConnectionState.Connected, connection.State);
            }
        }

        [Test]
        public void AnUnreachableServerIsRetriedWithoutBlockingTheCaller()
        {
            int port = server.Port;
            server.Dispose();
            Connect(settings => settings.Port = port);
            FakeServer.Eventually(() => connection.LastProblem != null, "the failure is reported");
            StringAssert.Contains("cannot connect", connection.LastProblem);
            Assert.IsFalse(connection.InSession);
            Assert.AreEqual(-1, connection.SendReset());
            server = new FakeServer();
        }

        [Test]
        public void CloseSaysByeAndEnds()
        {
            Connect();
            using (var peer = Open())
            {
                connection.Close();
                peer.Receive<Bye>();
                peer.Send(new Bye());
                Assert.IsTrue(connection.WaitForExit(TimeSpan.FromSeconds(10)));
                Assert.AreEqual(ConnectionState.Closed, connection.State);
            }
        }

        [Test]
        public void ARecordingStartsWithAResetAndHoldsWhatWasSent()
        {
            Connect();
            using (var peer = Open("s-1", 7))
            {
                var text = new StringWriter();
                Assert.IsTrue(connection.StartRecording(text, "unit", Json.Parse("{\"finite\": true}")));
                peer.Receive<Reset>();
                connection.SendControl(new ControlMessage { DirectionZ = 1, Intensity = 0.8, Skill = "dribble", Frames = 1 });
                peer.Receive<ControlMessage>();
                connection.StopRecording();
                var lines = text.ToString().Split(new[] { '\n' }, StringSplitOptions.RemoveEmptyEntries).Select(Json.Parse).ToArray();
                Assert.AreEqual(3, lines.Length);
                Assert.AreEqual(7, lines[0]["seed"].AsLong());
                Assert.AreEqual("{\"apply_frames\": 12}", Json.Write(lines[0]["feel"]));
                Assert.AreEqual("{\"protocol\": \"" + ProtocolVersion.Current + "\", \"fps\": 30, \"skills\": [\"dribble\", \"stand\"]}",
                                Json.Write(lines[0]["expect"]), "expects the protocol the server said in welcome");
                Assert.AreEqual("{}", Json.Write(lines[1]["reset"]));
                Assert.AreEqual("dribble", lines[2]["control"]["skill"].AsString());
                Assert.That(lines[2]["t"].AsDouble(), Is.GreaterThanOrEqualTo(lines[1]["t"].AsDouble()));
            }
        }

        static Frames EmptyFrames(long seq, double time)
        {
            return new Frames
            {
                Seq = seq, Time = time, StartFrame = 0, Count = 0, Skill = "dribble",
                Root = FloatArray.Zeros(0, 3), Rotations = FloatArray.Zeros(0, 1, 4), Joints = FloatArray.Zeros(0, 1, 3),
                Ball = FloatArray.Zeros(0, 3), BallControl = FloatArray.Zeros(0), Contacts = FloatArray.Zeros(0, Frames.ContactChannels),
                Seams = new int[0], Timings = new Timings { TickMs = 1, ModelMs = 0, Batch = 0 },
            };
        }
    }
}
