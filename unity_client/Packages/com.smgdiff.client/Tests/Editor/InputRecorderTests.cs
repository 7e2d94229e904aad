using System;
using System.IO;
using System.Linq;
using NUnit.Framework;
using SMGDiff.Core.Net;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    /// <summary>The recording format of PROTOCOL.md section 8, as `smgdiff replay` reads it.</summary>
    [TestFixture]
    public class InputRecorderTests
    {
        static string[] Record(Action<InputRecorder> events, RecordingHeader header)
        {
            var text = new StringWriter();
            using (var recorder = new InputRecorder(text, header)) events(recorder);
            var written = text.ToString();
            Assert.IsTrue(written.EndsWith("\n"), "every line ends with a newline");
            return written.Split(new[] { '\n' }, StringSplitOptions.RemoveEmptyEntries);
        }

        static RecordingHeader Header()
        {
            return new RecordingHeader
            {
                Name = "dribble-then-shoot", CreatedUtc = new DateTime(2026, 12, 13, 17, 0, 0, DateTimeKind.Utc),
                Client = "smgdiff-unity 0.1.0", Seed = 7, Feel = Json.Parse("{\"apply_frames\": 15}"),
                ExpectProtocol = "1.0", ExpectFps = 30, ExpectSkills = new[] { "dribble", "shoot" },
                Assertions = Json.Parse("{\"finite\": true, \"min_height_m\": -0.05}"),
            };
        }

        [Test]
        public void TheHeaderIsTheFirstLine()
        {
            var lines = Record(recorder => { }, Header());
            Assert.AreEqual(1, lines.Length);
            Assert.AreEqual(
                "{\"format\": \"smgdiff-recording\", \"version\": \"1.1\", \"name\": \"dribble-then-shoot\", " +
                "\"created\": \"2026-12-13T17:00:00Z\", \"client\": \"smgdiff-unity 0.1.0\", \"seed\": 7, " +
                "\"feel\": {\"apply_frames\": 15}, \"expect\": {\"protocol\": \"1.0\", \"fps\": 30, \"skills\": [\"dribble\", \"shoot\"]}, " +
                "\"assertions\": {\"finite\": true, \"min_height_m\": -0.05}}",
                lines[0]);
        }

        [Test]
        public void AMinimalHeaderHasOnlyTheRequiredFields()
        {
            var lines = Record(recorder => { }, new RecordingHeader { Seed = 3 });
            Assert.AreEqual("{\"format\": \"smgdiff-recording\", \"version\": \"1.1\", \"seed\": 3}", lines[0]);
        }

        [Test]
        public void EventsCarryTheMessagesWithoutTypeSeqAndTime()
        {
            var control = new ControlMessage { Seq = 9, Time = 1.0, DirectionX = 0.0, DirectionZ = 1.0, Intensity = 0.8, Skill = "dribble", Frames = 1 };
            var lines = Record(recorder =>
            {
                recorder.Record(0.0333, control.ToValue());
                recorder.Record(2.5, new Config { Seq = 10, Feel = Json.Parse("{\"hfte_bias\": 0.6}") }.ToValue());
                recorder.Record(4.0, new Reset { Seq = 11, Seed = 3 }.ToValue());
                recorder.Record(4.1, new Ping { Seq = 12, Time = 4.1 }.ToValue());
                control.NewBall = true;
                recorder.Record(4.2, control.ToValue());
                Assert.AreEqual(5, recorder.Events);
            }, Header());
            CollectionAssert.AreEqual(new[]
            {
                "{\"t\": 0.0333, \"control\": {\"direction\": [0.0, 1.0], \"intensity\": 0.8, \"skill\": \"dribble\", \"frames\": 1}}",
                "{\"t\": 2.5, \"config\": {\"hfte_bias\": 0.6}}",
                "{\"t\": 4.0, \"reset\": {\"seed\": 3}}",
                "{\"t\": 4.1, \"ping\": {}}",
                "{\"t\": 4.2, \"control\": {\"direction\": [0.0, 1.0], \"intensity\": 0.8, \"skill\": \"dribble\", \"frames\": 1, \"new_ball\": true}}",
            }, lines.Skip(1).ToArray());
        }

        [Test]
        public void TimesNeverGoBack()
        {
            var ping = new Ping { Seq = 1, Time = 0 }.ToValue();
            var lines = Record(recorder =>
            {
                recorder.Record(1.0, ping);
                recorder.Record(0.999, ping);
            }, Header());
            Assert.AreEqual(1.0, Json.Parse(lines[2])["t"].AsDouble());
        }

        [Test]
        public void OnlyClientInputIsRecorded()
        {
            var text = new StringWriter();
            using (var recorder = new InputRecorder(text, Header()))
            {
                Assert.Throws<ArgumentException>(() => recorder.Record(0, new Bye().ToValue()));
            }
        }

        [Test]
        public void AFileRecordingHasNoByteOrderMark()
        {
            var path = Path.Combine(Path.GetTempPath(), "smgdiff-recorder-" + Guid.NewGuid().ToString("N") + ".jsonl");
            try
            {
                using (var recorder = InputRecorder.ToFile(path, Header())) recorder.Record(0.5, new Ping { Seq = 0, Time = 0.5 }.ToValue());
                var bytes = File.ReadAllBytes(path);
                Assert.AreEqual((byte)'{', bytes[0]);
                Assert.AreEqual(2, File.ReadAllLines(path).Length);
            }
            finally
            {
                File.Delete(path);
            }
        }
    }
}
