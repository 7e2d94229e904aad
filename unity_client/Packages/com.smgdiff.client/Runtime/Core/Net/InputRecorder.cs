using System;
using System.Globalization;
using System.IO;
using System.Text;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Core.Net
{
    /// <summary>The header line of a recording (PROTOCOL.md section 8). Null fields are left out.</summary>
    public sealed class RecordingHeader
    {
        public const string Format = "smgdiff-recording";
        public const string FormatVersion = "1.1";   // 1.1: a control may carry new_ball

        public string Name;
        public DateTime? CreatedUtc;
        public string Client;
        public long Seed;
        /// <summary>ControlFeel changes the replay sends in hello.</summary>
        public MsgValue Feel;
        /// <summary>What the server must offer: protocol version, fps, skills (each optional).</summary>
        public string ExpectProtocol;
        public int? ExpectFps;
        public string[] ExpectSkills;
        /// <summary>A map of the assertions replay checks, e.g. {"finite": true, "min_height_m": -0.05}.</summary>
        public MsgValue Assertions;

        public MsgValue ToValue()
        {
            var expect = MsgValue.Map().AddIfPresent("protocol", ExpectProtocol).AddIfPresent("fps", ExpectFps)
                .AddIfPresent("skills", ExpectSkills == null ? null : MsgValue.Strings(ExpectSkills)).Build();
            string created = CreatedUtc.HasValue
                ? CreatedUtc.Value.ToUniversalTime().ToString("yyyy-MM-ddTHH:mm:ssZ", CultureInfo.InvariantCulture)
                : null;
            return MsgValue.Map().Add("format", Format).Add("version", FormatVersion).AddIfPresent("name", Name)
                .AddIfPresent("created", created).AddIfPresent("client", Client).Add("seed", Seed)
                .AddIfPresent("feel", Feel).AddIfPresent("expect", expect.Entries.Count > 0 ? expect : null)
                .AddIfPresent("assertions", Assertions).Build();
        }
    }

    /// <summary>
    /// Writes a play session as a recording: the header, then one JSON line per control, config,
    /// reset or ping, timed in seconds since the recording started, so `smgdiff replay` can
    /// play it again in CI. Thread-safe: the connection's thread records what it sends.
    /// </summary>
    public sealed class InputRecorder : IDisposable
    {
        readonly object gate = new object();
        readonly TextWriter writer;
        double lastTime;
        bool closed;

        /// <summary>Writes the header at once; the recorder owns `writer` and closes it.</summary>
        public InputRecorder(TextWriter writer, RecordingHeader header)
        {
            this.writer = writer ?? throw new ArgumentNullException(nameof(writer));
            WriteLine(header.ToValue());
        }

        /// <summary>A recorder writing a new UTF-8 file (without a byte order mark, which JSON readers refuse).</summary>
        public static InputRecorder ToFile(string path, RecordingHeader header)
        {
            return new InputRecorder(new StreamWriter(path, false, new UTF8Encoding(false)), header);
        }

        public int Events { get; private set; }

        /// <summary>
        /// Records a message the client sent (its wire map, with "type"), `seconds` after the
        /// recording started: control, config, reset or ping.
        /// </summary>
        public void Record(double seconds, MsgValue message)
        {
            var type = message["type"].AsString();
            MsgValue body;
            if (type == Config.TypeName) body = message["feel"];
            else if (type == ControlMessage.TypeName || type == Reset.TypeName || type == Ping.TypeName) body = message.Without("type", "seq", "time");
            else throw new ArgumentException("a recording holds control, config, reset and ping, not " + type);
            lock (gate)
            {
                if (closed) return;
                // Events are in time order; a clock read on another thread may be a hair behind.
                // Microseconds are plenty for a 30 fps input stream and keep the lines short.
                lastTime = Math.Max(lastTime, Math.Round(seconds, 6));
                WriteLine(MsgValue.Map().Add("t", lastTime).Add(type, body).Build());
                Events++;
            }
        }

        void WriteLine(MsgValue line)
        {
            lock (gate) writer.Write(Json.Write(line) + "\n");
        }

        public void Dispose()
        {
            lock (gate)
            {
                if (closed) return;
                closed = true;
                writer.Dispose();
            }
        }
    }
}
