using System;
using System.Collections.Generic;
using System.IO;
using System.Linq;
using NUnit.Framework;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    /// <summary>
    /// The shared vectors of protocol/vectors (PROTOCOL.md section 9), which the Python tests run
    /// too: each message decodes to the logical message and encodes back to exactly its bytes,
    /// both as a plain value and through the typed message.
    /// </summary>
    [TestFixture]
    public class ProtocolVectorTests
    {
        static readonly string[] EveryMessageType =
        {
            "hello", "control", "config", "reset", "ping", "bye",
            "welcome", "frames", "configured", "ready", "pong", "error",
        };

        // Runs while the Test Runner lists the tests, so it must not throw: outside the repository
        // it gives one case, ignored with the reason.
        public static IEnumerable<TestCaseData> MessageVectors()
        {
            if (RepositoryPaths.Vectors == null) return new[] { new TestCaseData("none").Ignore(RepositoryPaths.NotInRepository) };
            return VectorNames().Select(name => new TestCaseData(name));
        }

        static IEnumerable<string> VectorNames()
        {
            return Directory.GetFiles(RepositoryPaths.VectorFolder(), "*.json").Select(Path.GetFileNameWithoutExtension)
                .Where(name => name != "framing").OrderBy(name => name, StringComparer.Ordinal);
        }

        static MsgValue ReadVector(string name)
        {
            return Json.Parse(File.ReadAllText(RepositoryPaths.Vector(name)));
        }

        /// <summary>The vector's logical message, with {"$bin": hex} turned back into binary.</summary>
        static MsgValue LogicalMessage(MsgValue json)
        {
            if (json.Kind == MsgKind.Array) return MsgValue.Array(json.Items.Select(LogicalMessage));
            if (json.Kind != MsgKind.Map) return json;
            if (json.Entries.Count == 1 && json.TryGet("$bin", out var hex)) return MsgValue.FromBinary(Hex.Parse(hex.AsString()));
            return MsgValue.Map(json.Entries.Select(entry => new KeyValuePair<MsgValue, MsgValue>(entry.Key, LogicalMessage(entry.Value))));
        }

        [Test]
        public void EveryMessageTypeHasAVector()
        {
            var types = VectorNames().Select(name => ReadVector(name)["message"]["type"].AsString()).ToList();
            CollectionAssert.IsSubsetOf(EveryMessageType, types);
        }

        [TestCaseSource("MessageVectors")]
        public void DecodesToTheLogicalMessage(string name)
        {
            var vector = ReadVector(name);
            var decoded = MsgPackReader.Decode(Hex.Parse(vector["msgpack_hex"].AsString()));
            Assert.AreEqual(LogicalMessage(vector["message"]), decoded);
        }

        [TestCaseSource("MessageVectors")]
        public void EncodesToTheExactBytes(string name)
        {
            var vector = ReadVector(name);
            var encoded = MsgPackWriter.Encode(LogicalMessage(vector["message"]));
            Assert.AreEqual(vector["msgpack_hex"].AsString(), Hex.Format(encoded));
        }

        [TestCaseSource("MessageVectors")]
        public void TypedMessageRoundTripsToTheExactBytes(string name)
        {
            var bytes = Hex.Parse(ReadVector(name)["msgpack_hex"].AsString());
            var message = MessageCodec.Decode(bytes);
            Assert.IsNotInstanceOf<UnknownMessage>(message, "a message type this client does not know");
            Assert.AreEqual(Hex.Format(bytes), Hex.Format(MessageCodec.Encode(message)));
        }

        [Test]
        public void TypedFramesExposeTheArrays()
        {
            var frames = (Frames)MessageCodec.Decode(Hex.Parse(ReadVector("frames")["msgpack_hex"].AsString()));
            Assert.AreEqual(frames.Count, frames.Root.Shape[0]);
            Assert.AreEqual(24, frames.JointCount);
            Assert.AreEqual(1.0f, frames.Rotations[0, 0, 0], "rotations are (w, x, y, z)");
            Assert.AreEqual(frames.Root[1, 2], frames.Joints[1, 0, 2], "joint 0 sits at the root");
            Assert.IsNotNull(frames.Trajectory);
            Assert.AreEqual(Trajectories.RowWidth, frames.Trajectory.Blended.Shape[1]);
        }

        [Test]
        public void TypedWelcomeDescribesTheSkeleton()
        {
            var welcome = (Welcome)MessageCodec.Decode(Hex.Parse(ReadVector("welcome")["msgpack_hex"].AsString()));
            Assert.AreEqual(24, welcome.JointCount);
            Assert.AreEqual(-1, welcome.Parents[0]);
            Assert.IsTrue(welcome.RestOffsets.HasShape(24, 3));
            Assert.IsTrue(ProtocolVersion.IsCompatible(welcome.Version));
            Assert.Greater(welcome.Limits.MaxMessageBytes, 0);
        }

        [Test]
        public void FramingVectorSplitsIntoItsMessages()
        {
            var vector = ReadVector("framing");
            var stream = Hex.Parse(vector["stream"].AsString());
            var messages = vector["messages"].Items.Select(item => item.AsString()).ToList();
            int limit = (int)vector["max_message_bytes"].AsLong();
            foreach (var read in vector["reads"].Items)
            {
                var reader = new FrameReader(limit);
                var received = new List<byte[]>();
                int offset = 0;
                foreach (var size in read["sizes"].Items.Select(item => (int)item.AsLong()))
                {
                    received.AddRange(reader.Append(stream, offset, size));
                    offset += size;
                }
                Assert.AreEqual(stream.Length, offset, read["name"].AsString());
                CollectionAssert.AreEqual(messages, received.Select(Hex.Format), read["name"].AsString());
                Assert.AreEqual(0, reader.Pending);
            }
        }

        [Test]
        public void FramingVectorEncodesItsStream()
        {
            var vector = ReadVector("framing");
            var framed = vector["messages"].Items.SelectMany(item => Framing.Frame(Hex.Parse(item.AsString()))).ToArray();
            Assert.AreEqual(vector["stream"].AsString(), Hex.Format(framed));
        }

        [Test]
        public void FramingVectorErrorsBreakTheStream()
        {
            var vector = ReadVector("framing");
            int limit = (int)vector["max_message_bytes"].AsLong();
            foreach (var error in vector["errors"].Items)
            {
                var bytes = Hex.Parse(error["stream"].AsString());
                var reader = new FrameReader(limit);
                Assert.Throws<ProtocolException>(() => reader.Append(bytes, 0, bytes.Length), error["name"].AsString());
                Assert.Throws<ProtocolException>(() => reader.Append(new byte[] { 1 }, 0, 1), "a broken stream stays broken");
            }
        }
    }

    /// <summary>Hex as the vectors write it: lowercase byte pairs separated by spaces.</summary>
    static class Hex
    {
        public static byte[] Parse(string text)
        {
            var digits = text.Replace(" ", "");
            var bytes = new byte[digits.Length / 2];
            for (int i = 0; i < bytes.Length; i++) bytes[i] = Convert.ToByte(digits.Substring(2 * i, 2), 16);
            return bytes;
        }

        public static string Format(byte[] bytes)
        {
            return string.Join(" ", bytes.Select(b => b.ToString("x2")));
        }
    }
}
