using System;
using System.Linq;
using System.Net;
using System.Net.Sockets;
using System.Threading;
using SMGDiff.Core.Control;
using SMGDiff.Core.Geometry;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    /// <summary>
    /// A stand-in for `smgdiff serve` that plays by itself, for tests of a whole client: the
    /// PlayMode smoke tests (Tests/Runtime) and their engine-free twin here (FakeMotionServerTests).
    /// It answers hello with FakeServer's one-joint welcome and every control with the frames it
    /// asks for, the pelvis walking the control's direction at intensity x WalkSpeed; a hello that
    /// resumes the session goes on from the frame and the place it had reached. DropConnection cuts
    /// the link as a lost network would. Made with an older protocol version it answers as a server
    /// of that version: its welcome says that version and lists (from 1.1) only the feel fields the
    /// version has, and a hello or config naming another feel field is refused with bad_config, the
    /// session left unopened, as smgdiff serve refuses a field it does not know. One background
    /// thread does all of it and never throws: what went wrong there is kept in Problem for the test
    /// to assert on.
    /// </summary>
    public sealed class FakeMotionServer : IDisposable
    {
        /// <summary>Metres a second at intensity 1.</summary>
        public const double WalkSpeed = 3.0;
        public const float PelvisHeight = 0.9f;
        public const string SessionId = "walk-1";
        const int PollMicroseconds = 20000;

        /// <summary>W held, the camera at yaw 0: the pelvis walks along +Z (the same in Unity's frame and the server's).</summary>
        public static DeviceState ForwardHeld => new DeviceState { Keys = new Vec2(0f, 1f) };

        readonly TcpListener listener = new TcpListener(IPAddress.Loopback, 0);
        readonly Thread thread;
        readonly object gate = new object();
        volatile bool stopping;
        Socket current;
        string problem;
        int connections, resumes, byes, refusals;
        readonly FeelSchema feelSchema;

        // The session, touched only by the server's thread.
        bool started;
        long nextFrame;
        double x, z;
        int fps;
        MsgValue feel;

        /// <summary>A server of protocol `version` (this client's own by default).</summary>
        public FakeMotionServer(string version = ProtocolVersion.Current)
        {
            Version = version;
            feelSchema = FeelSchema.Builtin.AsOf(version);
            listener.Start();
            Port = ((IPEndPoint)listener.LocalEndpoint).Port;
            thread = new Thread(Serve) { IsBackground = true, Name = "fake-motion-server" };
            thread.Start();
        }

        public int Port { get; }

        /// <summary>The protocol version it speaks.</summary>
        public string Version { get; }

        /// <summary>Hellos and configs refused for a feel field this version does not have.</summary>
        public int Refusals => Volatile.Read(ref refusals);

        /// <summary>Connections accepted so far.</summary>
        public int Connections => Volatile.Read(ref connections);

        /// <summary>Hellos that resumed the session (a reconnect that kept the player).</summary>
        public int Resumes => Volatile.Read(ref resumes);

        /// <summary>Byes received: sessions the client ended itself.</summary>
        public int Byes => Volatile.Read(ref byes);

        /// <summary>What went wrong on the server's thread (a message it cannot answer, a bad message), or null.</summary>
        public string Problem { get { lock (gate) return problem; } }

        /// <summary>Cuts the open connection with a reset, as a lost network does; the server keeps accepting.</summary>
        public void DropConnection()
        {
            lock (gate)
            {
                if (current == null) return;
                try { current.LingerState = new LingerOption(true, 0); } catch (Exception error) when (error is SocketException || error is ObjectDisposedException) { }
                current.Close();
                current = null;
            }
        }

        public void Dispose()
        {
            stopping = true;
            thread.Join(TimeSpan.FromSeconds(5));
            DropConnection();
            listener.Stop();
        }

        void Serve()
        {
            try
            {
                while (!stopping)
                {
                    // Polls, so that Dispose and DropConnection never depend on a blocked call waking up.
                    if (!listener.Server.Poll(PollMicroseconds, SelectMode.SelectRead)) continue;
                    Socket socket = listener.AcceptSocket();
                    lock (gate) current = socket;
                    Interlocked.Increment(ref connections);
                    Talk(socket);
                    lock (gate)
                    {
                        if (current == socket) current = null;
                    }
                    socket.Close();
                }
            }
            catch (Exception error)
            {
                lock (gate) problem = problem ?? error.ToString();
            }
        }

        void Talk(Socket socket)
        {
            var reader = new FrameReader(1 << 20);
            var buffer = new byte[4096];
            while (!stopping)
            {
                int count;
                try
                {
                    if (!socket.Poll(PollMicroseconds, SelectMode.SelectRead)) continue;
                    count = socket.Receive(buffer);
                }
                catch (Exception error) when (error is SocketException || error is ObjectDisposedException) { return; }
                if (count == 0) return;  // the client closed the connection
                foreach (byte[] payload in reader.Append(buffer, 0, count))
                {
                    Message reply = Answer(MessageCodec.Decode(payload));
                    try { socket.Send(Framing.Frame(MessageCodec.Encode(reply))); }
                    catch (Exception error) when (error is SocketException || error is ObjectDisposedException) { return; }
                    if (reply is Bye) return;
                }
            }
        }

        Message Answer(Message message)
        {
            if (message is Hello hello) return (Message)Refused("hello", hello.Feel, null) ?? Open(hello);
            if (message is ControlMessage control) return Walk(control);
            if (message is Config config) return (Message)Refused("config", config.Feel, config.Seq) ?? new Configured { Seq = config.Seq, Feel = config.Feel };
            if (message is Ping ping) return new Pong { Seq = ping.Seq, Time = ping.Time, ServerTime = 0 };
            if (message is Reset reset)
            {
                nextFrame = 0;
                x = z = 0;
                return new Ready { Seq = reset.Seq, Seed = reset.Seed ?? 0 };
            }
            if (message is Bye)
            {
                Interlocked.Increment(ref byes);
                return new Bye();
            }
            throw new ProtocolException("FakeMotionServer does not answer " + message.Type);
        }

        /// <summary>bad_config when `feel` names a field this version does not have, else null.</summary>
        ServerError Refused(string message, MsgValue feel, long? seq)
        {
            if (feel == null) return null;
            string[] unknown = feel.Entries.Select(entry => entry.Key.AsString()).Where(name => feelSchema.Find(name) == null).ToArray();
            if (unknown.Length == 0) return null;
            Interlocked.Increment(ref refusals);
            return new ServerError
            {
                Code = ErrorCodes.BadConfig, Seq = seq, Fatal = false,
                Text = message + ".feel names unknown ControlFeel fields ['" + string.Join("', '", unknown) + "']",
            };
        }

        Welcome Open(Hello hello)
        {
            bool resumed = started && hello.Resume == SessionId;
            if (resumed) Interlocked.Increment(ref resumes);
            else
            {
                started = true;
                nextFrame = 0;
                x = z = 0;
            }
            Welcome welcome = FakeServer.Welcome(SessionId, hello.Seed ?? 0, resumed);
            welcome.Version = Version;
            // The schema came with 1.1, as a server writes it (without the built-in one's "since").
            if (ProtocolVersion.Has(Version, "1.1"))
                welcome.FeelSchema = MsgValue.Array(feelSchema.ToValue().Items.Select(entry => entry.Without("since")));
            // The session plays the client's preset, as smgdiff serve does with hello.feel.
            if (!resumed) feel = hello.Feel ?? welcome.Feel;
            welcome.Feel = feel;
            fps = welcome.Fps;
            return welcome;
        }

        /// <summary>The frames a control asks for: the pelvis steps along its direction, upright, the ball left at the origin.</summary>
        Frames Walk(ControlMessage control)
        {
            int count = control.Frames ?? 1;
            double length = Math.Sqrt(control.DirectionX * control.DirectionX + control.DirectionZ * control.DirectionZ);
            double step = length > 0 ? control.Intensity * WalkSpeed / fps / length : 0;
            var root = new float[count * 3];
            var rotations = new float[count * 4];
            for (int frame = 0; frame < count; frame++)
            {
                x += control.DirectionX * step;
                z += control.DirectionZ * step;
                root[frame * 3] = (float)x;
                root[frame * 3 + 1] = PelvisHeight;
                root[frame * 3 + 2] = (float)z;
                rotations[frame * 4] = 1f;  // the identity, w first
            }
            var frames = new Frames
            {
                Seq = control.Seq, Time = control.Time, StartFrame = nextFrame, Count = count, Skill = control.Skill,
                Root = new FloatArray(new[] { count, 3 }, root),
                Rotations = new FloatArray(new[] { count, 1, 4 }, rotations),
                Joints = new FloatArray(new[] { count, 1, 3 }, (float[])root.Clone()),
                Ball = FloatArray.Zeros(count, 3), BallControl = FloatArray.Zeros(count),
                Contacts = FloatArray.Zeros(count, Frames.ContactChannels),
                Seams = new int[0], Timings = new Timings { TickMs = 1, ModelMs = 0, Batch = 1 },
            };
            nextFrame += count;
            return frames;
        }
    }
}
