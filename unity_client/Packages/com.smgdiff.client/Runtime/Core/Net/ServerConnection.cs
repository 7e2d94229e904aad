using System;
using System.Collections.Concurrent;
using System.Collections.Generic;
using System.Diagnostics;
using System.IO;
using System.Linq;
using System.Net;
using System.Net.Sockets;
using System.Threading;
using SMGDiff.Core.Control;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Core.Net
{
    /// <summary>
    /// A session with `smgdiff serve` over plain TCP (PROTOCOL.md sections 2 and 5), run on
    /// background threads so that the caller's thread (Unity's main thread) never waits on the
    /// network: Send* encode and enqueue, TryReceive dequeues, Close and Dispose only signal.
    ///
    /// One worker thread connects, says hello, sends what is queued and a ping when idle; one
    /// reader thread per TCP connection cuts the stream into messages. When the link is lost
    /// (closed, silent, refused) the worker reconnects with exponential backoff and sends hello
    /// again with the session id (resume), seed and every ControlFeel change the server accepted,
    /// so the player goes on where it was or, if the server lost it, starts over with the same feel.
    /// Each welcome is delivered to the caller: `Resumed` false means frame numbers start again at 0.
    ///
    /// Hello goes out before the welcome says which protocol version the server speaks, and a
    /// server refuses a feel field newer than itself (bad_config). So a hello refused with
    /// bad_config that carried feel fields newer than protocol 1.0 (the built-in schema's "since")
    /// is sent once more, on the same connection, without them (FeelFallback says so); any other
    /// refused hello, and a second one, stops the connection.
    /// </summary>
    public sealed class ServerConnection : IDisposable
    {
        readonly ConnectionSettings settings;
        readonly Stopwatch clock = Stopwatch.StartNew();
        readonly ConcurrentQueue<Message> inbound = new ConcurrentQueue<Message>();
        readonly ConcurrentQueue<Outgoing> outgoing = new ConcurrentQueue<Outgoing>();
        readonly AutoResetEvent wake = new AutoResetEvent(false);
        readonly Thread worker;

        // Session facts re-sent in hello after a reconnect; the reader thread updates them.
        readonly object sessionGate = new object();
        string sessionId;
        long seed;
        MsgValue feelChanges;
        readonly Dictionary<long, MsgValue> pendingConfigs = new Dictionary<long, MsgValue>();

        volatile int state = (int)ConnectionState.NotStarted;
        volatile bool started, stopRequested, closeRequested;
        volatile Link link;
        volatile Welcome welcome;
        volatile string lastProblem;
        volatile string feelFallback;
        volatile InputRecorder recorder;
        double recordingStart;
        long nextSeq = -1;
        int reconnects, protocolErrors;

        public ServerConnection(ConnectionSettings settings)
        {
            this.settings = settings ?? throw new ArgumentNullException(nameof(settings));
            seed = settings.Seed;
            feelChanges = settings.Feel;
            worker = new Thread(Run) { IsBackground = true, Name = "smgdiff-connection" };
        }

        public ConnectionState State => (ConnectionState)state;
        public bool InSession => State == ConnectionState.Connected;
        /// <summary>The latest welcome (skeleton, fps, skills, feel, limits); null before the first.</summary>
        public Welcome Welcome => welcome;
        /// <summary>Why the latest connection failed or what went wrong last, in words; null when nothing did.</summary>
        public string LastProblem => lastProblem;
        /// <summary>
        /// Set once a server refused hello's feel and opened the session without the fields newer
        /// than protocol 1.0 (an older server): what was left out and why, in words; null otherwise.
        /// </summary>
        public string FeelFallback => feelFallback;

        /// <summary>Sessions opened after the first one (resumed or not).</summary>
        public int Reconnects => Volatile.Read(ref reconnects);
        /// <summary>Server messages that could not be read (dropped). Should stay 0.</summary>
        public int ProtocolErrors => Volatile.Read(ref protocolErrors);
        public LatencyTracker Latency { get; } = new LatencyTracker();

        /// <summary>This connection's monotonic clock in seconds; control.time and ping.time use it.</summary>
        public double Now => clock.Elapsed.TotalSeconds;

        public long Seed { get { lock (sessionGate) return seed; } }

        /// <summary>Every ControlFeel change the server accepted (and the settings' initial one), merged; null when none.</summary>
        public MsgValue FeelChanges { get { lock (sessionGate) return feelChanges; } }

        public void Start()
        {
            if (State != ConnectionState.NotStarted) throw new InvalidOperationException("a connection starts once");
            state = (int)ConnectionState.Connecting;
            started = true;
            worker.Start();
        }

        /// <summary>The next message from the server, if one has arrived (pongs of keepalive pings are not delivered).</summary>
        public bool TryReceive(out Message message) { return inbound.TryDequeue(out message); }

        /// <summary>
        /// Sends the input with this connection's next seq and its clock as time (for the round
        /// trip). Returns the seq, or -1 when there is no session to send to.
        /// </summary>
        public long SendControl(ControlMessage control)
        {
            return Enqueue(seq => control.Stamped(seq, Now));
        }

        /// <summary>Sends ControlFeel changes; they are kept for reconnects once the server accepts them.</summary>
        public long SendConfig(MsgValue feel)
        {
            return Enqueue(seq =>
            {
                lock (sessionGate) pendingConfigs[seq] = feel;
                return new Config { Seq = seq, Feel = feel };
            });
        }

        /// <summary>Puts the player back at frame 0, with a new seed or (null) the session's.</summary>
        public long SendReset(long? newSeed = null)
        {
            return Enqueue(seq => new Reset { Seq = seq, Seed = newSeed });
        }

        /// <summary>
        /// Starts writing what this client sends to a recording (PROTOCOL.md section 8). The
        /// header takes the session's seed, feel and the welcome's protocol, fps and skills; the
        /// first event resets the player, so the replay starts from the same state as the live
        /// session. False when there is no session.
        /// </summary>
        public bool StartRecording(TextWriter writer, string name, MsgValue assertions)
        {
            var current = welcome;
            if (!InSession || current == null) return false;
            StopRecording();
            var header = new RecordingHeader
            {
                Name = name, CreatedUtc = DateTime.UtcNow, Client = settings.Client, Seed = Seed, Feel = FeelChanges,
                ExpectProtocol = current.Version, ExpectFps = current.Fps, ExpectSkills = current.Skills, Assertions = assertions,
            };
            recordingStart = Now;
            recorder = new InputRecorder(writer, header);
            return SendReset() >= 0;
        }

        public void StopRecording()
        {
            var stopped = recorder;
            recorder = null;
            stopped?.Dispose();
        }

        /// <summary>Ends the session politely (bye, then the connection closes); returns at once.</summary>
        public void Close()
        {
            if (State == ConnectionState.NotStarted)
            {
                state = (int)ConnectionState.Closed;
                return;
            }
            closeRequested = true;
            wake.Set();
        }

        /// <summary>Stops at once: no bye; the socket closes so the threads end promptly. Returns at once.</summary>
        public void Dispose()
        {
            stopRequested = true;
            wake.Set();
            link?.Close();
            StopRecording();
            if (State == ConnectionState.NotStarted) state = (int)ConnectionState.Closed;
        }

        /// <summary>Blocks until the worker thread has ended: for console programs and tests, never for a game loop.</summary>
        public bool WaitForExit(TimeSpan timeout)
        {
            return !started || worker.Join(timeout);
        }

        long Enqueue(Func<long, Message> build)
        {
            if (!InSession || stopRequested || closeRequested) return -1;
            long seq = Interlocked.Increment(ref nextSeq) & uint.MaxValue;
            var value = build(seq).ToValue();
            var payload = MsgPackWriter.Encode(value);
            var limit = welcome?.Limits.MaxMessageBytes ?? long.MaxValue;
            if (payload.Length > limit)
            {
                lastProblem = value["type"].AsString() + " of " + payload.Length + " bytes is over the server's limit of " + limit;
                lock (sessionGate) pendingConfigs.Remove(seq);
                return -1;
            }
            outgoing.Enqueue(new Outgoing(Framing.Frame(payload), value, Now));
            wake.Set();
            return seq;
        }

        // ----------------------------------------------------------------------------------
        // The worker thread

        enum Outcome { Lost, Fatal, Closed, Stopped }

        void Run()
        {
            var retry = new RetryDelay(settings.RetryInitialSeconds, settings.RetryMaxSeconds, Environment.TickCount);
            bool everConnected = false;
            while (!stopRequested && !closeRequested)
            {
                state = (int)ConnectionState.Connecting;
                var opened = Connect();
                if (opened != null)
                {
                    link = opened;
                    var outcome = RunSession(opened, ref everConnected, retry);
                    opened.Close();
                    if (outcome == Outcome.Fatal)
                    {
                        state = (int)ConnectionState.Failed;
                        return;
                    }
                    if (outcome != Outcome.Lost) break;
                }
                if (!settings.Reconnect)
                {
                    state = (int)ConnectionState.Failed;
                    return;
                }
                state = (int)ConnectionState.WaitingToRetry;
                WaitUntil(Now + retry.Next(), () => stopRequested || closeRequested);
            }
            state = (int)ConnectionState.Closed;
        }

        Link Connect()
        {
            Socket socket = null;
            try
            {
                var address = Resolve(settings.Host);
                socket = new Socket(address.AddressFamily, SocketType.Stream, ProtocolType.Tcp) { NoDelay = true };
                socket.SendTimeout = (int)(settings.SilenceTimeoutSeconds * 1000);
                var pending = socket.BeginConnect(new IPEndPoint(address, settings.Port), null, null);
                double deadline = Now + settings.ConnectTimeoutSeconds;
                while (!pending.IsCompleted)
                {
                    if (stopRequested || closeRequested || Now >= deadline)
                    {
                        if (!stopRequested && !closeRequested) lastProblem = "no TCP connection to " + Where + " within " + settings.ConnectTimeoutSeconds + " s";
                        socket.Close();
                        return null;
                    }
                    WaitHandle.WaitAny(new[] { pending.AsyncWaitHandle, wake }, Milliseconds(deadline - Now));
                }
                socket.EndConnect(pending);
                return new Link(this, socket);
            }
            catch (Exception error) when (error is SocketException || error is ObjectDisposedException || error is ArgumentException)
            {
                lastProblem = "cannot connect to " + Where + ": " + error.Message;
                socket?.Close();
                return null;
            }
        }

        static IPAddress Resolve(string host)
        {
            if (IPAddress.TryParse(host, out var address)) return address;
            // The server listens on IPv4 by default; prefer it over "localhost" as ::1.
            var addresses = Dns.GetHostAddresses(host);
            foreach (var candidate in addresses) if (candidate.AddressFamily == AddressFamily.InterNetwork) return candidate;
            if (addresses.Length == 0) throw new ArgumentException("host " + host + " has no address");
            return addresses[0];
        }

        string Where => settings.Host + ":" + settings.Port;

        Outcome RunSession(Link current, ref bool everConnected, RetryDelay retry)
        {
            state = (int)ConnectionState.Handshaking;
            string[] leftOut = null;
            while (true)
            {
                Hello hello;
                lock (sessionGate)
                {
                    hello = new Hello { Client = settings.Client, Token = settings.Token, Seed = seed, Feel = feelChanges, Resume = sessionId };
                }
                if (!current.Send(Framing.Frame(MessageCodec.Encode(hello)))) return Outcome.Lost;
                double deadline = Now + settings.HandshakeTimeoutSeconds;
                WaitUntil(deadline, () => stopRequested || current.Welcome != null || current.HandshakeError != null || current.Broken);
                if (stopRequested) return Outcome.Stopped;
                var error = current.HandshakeError;
                if (error == null) break;
                if (leftOut == null && error.Code == ErrorCodes.BadConfig && (leftOut = LeaveOutNewerFeel()) != null)
                {
                    current.HandshakeError = null;
                    lastProblem = "the server refused hello's feel (" + error + "); asking again without " + string.Join(", ", leftOut);
                    continue;
                }
                inbound.Enqueue(error);
                lastProblem = "the server refused the session: " + error;
                // The same hello gets the same answer (a feel field it does not know, a wrong
                // token, another major), so only a full, throttling (rate_limited: the hello was
                // not looked at) or failing server is worth asking again, after the backoff.
                bool worthRetrying = error.Code == ErrorCodes.ServerFull || error.Code == ErrorCodes.RateLimited ||
                                     error.Code == ErrorCodes.Internal;
                return worthRetrying ? Outcome.Lost : Outcome.Fatal;
            }
            if (current.Welcome == null)
            {
                if (!current.Broken) lastProblem = "no welcome from " + Where + " within " + settings.HandshakeTimeoutSeconds + " s";
                return Outcome.Lost;
            }

            if (leftOut != null)
                feelFallback = "the server (protocol " + current.Welcome.Version + ") refused the feel fields newer than protocol " +
                               ProtocolVersion.Oldest + " (" + string.Join(", ", leftOut) + "); the session plays without them";
            // Whatever was queued for an earlier connection belongs to a state the caller no longer sees.
            while (outgoing.TryDequeue(out _)) { }
            if (everConnected) Interlocked.Increment(ref reconnects);
            everConnected = true;
            retry.Reset();
            state = (int)ConnectionState.Connected;
            // Delivered only now, so a caller that answers the welcome at once finds the session open.
            inbound.Enqueue(current.Welcome);

            double lastSent = Now;
            while (true)
            {
                if (stopRequested) return Outcome.Stopped;
                if (closeRequested) return SayBye(current);
                if (current.Broken) return Outcome.Lost;
                if (Now - current.LastReceived > settings.SilenceTimeoutSeconds)
                {
                    lastProblem = "nothing from " + Where + " for " + settings.SilenceTimeoutSeconds + " s";
                    return Outcome.Lost;
                }
                while (outgoing.TryDequeue(out var item))
                {
                    // Recorded before it goes out, so whoever sees the message can see it recorded.
                    Record(item);
                    if (!current.Send(item.Framed)) return Outcome.Lost;
                    lastSent = Now;
                }
                if (Now - lastSent >= settings.KeepaliveSeconds)
                {
                    var ping = new Ping { Seq = Interlocked.Increment(ref nextSeq) & uint.MaxValue, Time = Now };
                    if (!current.Send(Framing.Frame(MessageCodec.Encode(ping)))) return Outcome.Lost;
                    lastSent = Now;
                }
                double nextCheck = Math.Min(lastSent + settings.KeepaliveSeconds, current.LastReceived + settings.SilenceTimeoutSeconds);
                wake.WaitOne(Milliseconds(nextCheck - Now + 0.001));
            }
        }

        Outcome SayBye(Link current)
        {
            if (current.Send(Framing.Frame(MessageCodec.Encode(new Bye()))))
            {
                WaitUntil(Now + 2.0, () => stopRequested || current.ByeReceived || current.Broken);
            }
            return Outcome.Closed;
        }

        void Record(Outgoing item)
        {
            var active = recorder;
            if (active == null || item.QueuedAt < recordingStart) return;
            var type = item.Value["type"].AsString();
            if (type == ControlMessage.TypeName || type == Config.TypeName || type == Reset.TypeName) active.Record(item.QueuedAt - recordingStart, item.Value);
        }

        /// <summary>Waits on `wake` until `done` or the deadline; `wake` is set by every event that could make `done` true.</summary>
        /// <summary>
        /// Drops the feel fields newer than protocol 1.0 from what hello sends (for good: an older
        /// server would refuse them on every reconnect). Their names, or null when hello carries none.
        /// The server's words are for people, so they are not read for the field it named.
        /// </summary>
        string[] LeaveOutNewerFeel()
        {
            lock (sessionGate)
            {
                if (feelChanges == null) return null;
                string[] newer = FeelSchema.Builtin.NewerThan(ProtocolVersion.Oldest).Where(name => feelChanges.TryGet(name, out _)).ToArray();
                if (newer.Length == 0) return null;
                feelChanges = feelChanges.Without(newer);
                return newer;
            }
        }

        void WaitUntil(double deadline, Func<bool> done)
        {
            while (!done() && Now < deadline) wake.WaitOne(Milliseconds(deadline - Now));
        }

        static int Milliseconds(double seconds) { return (int)Math.Max(1, Math.Ceiling(seconds * 1000)); }

        // ----------------------------------------------------------------------------------
        // The reader thread's handling of each message

        void Handle(Link current, byte[] payload)
        {
            Message message;
            try
            {
                message = MessageCodec.Decode(payload);
            }
            catch (ProtocolException error)
            {
                Interlocked.Increment(ref protocolErrors);
                lastProblem = "dropped a server message that could not be read: " + error.Message;
                return;
            }
            // mcs (the CI compiler) has no type patterns in switch, hence the chain of `is`.
            if (message is Welcome opened) Opened(current, opened);
            else if (message is Frames frames)
            {
                // Delivered first, so whoever sees the round trip counted finds the frames waiting.
                inbound.Enqueue(frames);
                Latency.AddControlReply(frames.Time, Now, frames.Timings.TickMs, frames.Timings.ModelMs);
            }
            else if (message is Pong pong) Latency.AddPingReply(pong.Time, Now);
            else if (message is Configured configured)
            {
                lock (sessionGate)
                {
                    if (pendingConfigs.TryGetValue(configured.Seq, out var accepted))
                    {
                        feelChanges = feelChanges == null ? accepted : feelChanges.MergedWith(accepted);
                        pendingConfigs.Remove(configured.Seq);
                    }
                }
                inbound.Enqueue(configured);
            }
            else if (message is Ready ready)
            {
                lock (sessionGate) seed = ready.Seed;
                inbound.Enqueue(ready);
            }
            else if (message is ServerError error)
            {
                // An answer to hello is the worker's to act on (and to deliver, unless it asks again).
                if (current.Welcome == null)
                {
                    current.HandshakeError = error;
                    wake.Set();
                    return;
                }
                if (error.Seq.HasValue) lock (sessionGate) pendingConfigs.Remove(error.Seq.Value);
                lastProblem = "the server said " + error;
                inbound.Enqueue(error);
            }
            else if (message is Bye)
            {
                current.ByeReceived = true;
                inbound.Enqueue(message);
            }
            wake.Set();
        }

        void Opened(Link current, Welcome opened)
        {
            if (!ProtocolVersion.IsCompatible(opened.Version))
            {
                current.HandshakeError = new ServerError
                {
                    Code = ErrorCodes.VersionMismatch, Fatal = true,
                    Text = "the server speaks protocol " + opened.Version + ", this client " + ProtocolVersion.Current,
                };
                return;
            }
            lock (sessionGate)
            {
                sessionId = opened.Session;
                seed = opened.Seed;
            }
            if (opened.ResumeFailed != null)
            {
                lastProblem = "the server could not resume the session (" + opened.ResumeFailed + "): a new session started";
            }
            welcome = opened;
            current.Welcome = opened;
        }

        /// <summary>A message queued by the caller: its bytes, its value (for the recorder) and when it was queued.</summary>
        struct Outgoing
        {
            public readonly byte[] Framed;
            public readonly MsgValue Value;
            public readonly double QueuedAt;

            public Outgoing(byte[] framed, MsgValue value, double queuedAt)
            {
                Framed = framed;
                Value = value;
                QueuedAt = queuedAt;
            }
        }

        /// <summary>One TCP connection and its reader thread.</summary>
        sealed class Link
        {
            readonly ServerConnection owner;
            readonly Socket socket;
            readonly FrameReader frames;
            long lastReceivedTicks;
            volatile bool broken, closing;

            public volatile Welcome Welcome;
            public volatile ServerError HandshakeError;
            public volatile bool ByeReceived;

            public Link(ServerConnection owner, Socket socket)
            {
                this.owner = owner;
                this.socket = socket;
                frames = new FrameReader(owner.settings.MaxIncomingMessageBytes);
                lastReceivedTicks = owner.clock.Elapsed.Ticks;
                new Thread(Read) { IsBackground = true, Name = "smgdiff-connection-reader" }.Start();
            }

            public bool Broken => broken;

            public double LastReceived => TimeSpan.FromTicks(Volatile.Read(ref lastReceivedTicks)).TotalSeconds;

            public bool Send(byte[] framed)
            {
                try
                {
                    socket.Send(framed);
                    return true;
                }
                catch (Exception error) when (error is SocketException || error is ObjectDisposedException)
                {
                    Break("sending failed: " + error.Message);
                    return false;
                }
            }

            public void Close()
            {
                closing = true;
                try
                {
                    socket.Shutdown(SocketShutdown.Both);
                }
                catch (Exception error) when (error is SocketException || error is ObjectDisposedException)
                {
                    // Already closed by the other side: nothing to shut down.
                }
                socket.Close();
            }

            void Read()
            {
                var buffer = new byte[64 * 1024];
                try
                {
                    while (true)
                    {
                        int count = socket.Receive(buffer);
                        if (count == 0)
                        {
                            Break("the server closed the connection");
                            return;
                        }
                        Volatile.Write(ref lastReceivedTicks, owner.clock.Elapsed.Ticks);
                        foreach (var payload in frames.Append(buffer, 0, count)) owner.Handle(this, payload);
                    }
                }
                catch (ProtocolException error)
                {
                    Break(error.Message);
                }
                catch (Exception error) when (error is SocketException || error is ObjectDisposedException)
                {
                    Break("receiving failed: " + error.Message);
                }
            }

            void Break(string why)
            {
                if (!closing && !broken) owner.lastProblem = why;
                broken = true;
                owner.wake.Set();
            }
        }
    }
}
