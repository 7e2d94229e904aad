using System;
using System.Diagnostics;
using System.Net;
using System.Net.Sockets;
using System.Threading;
using NUnit.Framework;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    /// <summary>
    /// A TCP server in the test process that the test drives step by step, for what a real
    /// server will not do on demand: drop a link, fall silent, refuse a version. Its calls
    /// block the test's thread with timeouts; the connection under test must not care.
    /// </summary>
    public sealed class FakeServer : IDisposable
    {
        const int TimeoutMs = 10000;
        readonly TcpListener listener = new TcpListener(IPAddress.Loopback, 0);

        public FakeServer() { listener.Start(); }

        public int Port => ((IPEndPoint)listener.LocalEndpoint).Port;

        public FakePeer Accept()
        {
            var accepting = listener.BeginAcceptSocket(null, null);
            Assert.IsTrue(accepting.AsyncWaitHandle.WaitOne(TimeoutMs), "the client did not connect");
            return new FakePeer(listener.EndAcceptSocket(accepting));
        }

        /// <summary>Whether a client is waiting to be accepted.</summary>
        public bool HasPendingConnection => listener.Pending();

        public void Dispose() { listener.Stop(); }

        /// <summary>A welcome with a one-joint skeleton.</summary>
        public static Welcome Welcome(string session, long seed, bool resumed = false)
        {
            return new Welcome
            {
                Version = ProtocolVersion.Current, Server = "fake 0", TrajectoryModel = "t", MotionModel = "m",
                Session = session, Resumed = resumed, Seed = seed, Fps = 30,
                JointNames = new[] { "pelvis" }, Parents = new[] { -1 }, RestOffsets = FloatArray.Zeros(1, 3),
                Skills = new[] { "dribble", "stand" }, BallRadius = 0.11, Feel = MsgValue.Map().Add("apply_frames", 15).Build(),
                Limits = new ServerLimits { MaxMessageBytes = 1 << 20, MaxSessions = 4, IdleTimeoutSeconds = 30, MaxFramesPerControl = 45 },
            };
        }

        /// <summary>Polls `condition` (set by the connection's threads) for up to 10 s.</summary>
        public static void Eventually(Func<bool> condition, string what)
        {
            var clock = Stopwatch.StartNew();
            while (!condition())
            {
                if (clock.ElapsedMilliseconds > TimeoutMs) Assert.Fail("timed out waiting until " + what);
                Thread.Sleep(5);
            }
        }
    }

    public sealed class FakePeer : IDisposable
    {
        readonly Socket socket;
        readonly FrameReader frames = new FrameReader(1 << 20);
        readonly System.Collections.Generic.Queue<byte[]> received = new System.Collections.Generic.Queue<byte[]>();

        public FakePeer(Socket socket)
        {
            this.socket = socket;
            socket.ReceiveTimeout = 10000;
        }

        public T Receive<T>() where T : Message
        {
            var message = Receive();
            Assert.IsInstanceOf<T>(message, "got " + message);
            return (T)message;
        }

        public Message Receive()
        {
            var buffer = new byte[4096];
            while (received.Count == 0)
            {
                int count = socket.Receive(buffer);
                Assert.Greater(count, 0, "the client closed the connection");
                foreach (var message in frames.Append(buffer, 0, count)) received.Enqueue(message);
            }
            return MessageCodec.Decode(received.Dequeue());
        }

        public void Send(Message message) { socket.Send(Framing.Frame(MessageCodec.Encode(message))); }

        public void Dispose() { socket.Close(); }
    }
}
