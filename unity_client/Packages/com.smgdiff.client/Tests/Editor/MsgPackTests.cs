using System;
using System.Linq;
using NUnit.Framework;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    /// <summary>The canonical writer's shortest forms, and a reader that takes any valid msgpack and refuses broken bytes.</summary>
    [TestFixture]
    public class MsgPackTests
    {
        [TestCase(0L, "00")]
        [TestCase(127L, "7f")]
        [TestCase(128L, "cc 80")]
        [TestCase(255L, "cc ff")]
        [TestCase(256L, "cd 01 00")]
        [TestCase(65536L, "ce 00 01 00 00")]
        [TestCase(4294967296L, "cf 00 00 00 01 00 00 00 00")]
        [TestCase(-1L, "ff")]
        [TestCase(-32L, "e0")]
        [TestCase(-33L, "d0 df")]
        [TestCase(-129L, "d1 ff 7f")]
        [TestCase(-32769L, "d2 ff ff 7f ff")]
        [TestCase(-2147483649L, "d3 ff ff ff ff 7f ff ff ff")]
        public void IntegersTakeTheirShortestForm(long value, string hex)
        {
            Assert.AreEqual(hex, Hex.Format(MsgPackWriter.Encode(MsgValue.From(value))));
            Assert.AreEqual(MsgValue.From(value), MsgPackReader.Decode(Hex.Parse(hex)));
        }

        [TestCase(0, "a0")]
        [TestCase(31, "bf")]
        [TestCase(32, "d9 20")]
        [TestCase(256, "da 01 00")]
        [TestCase(65536, "db 00 01 00 00")]
        public void StringHeadersTakeTheirShortestForm(int length, string header)
        {
            var bytes = MsgPackWriter.Encode(MsgValue.From(new string('a', length)));
            Assert.AreEqual(header, Hex.Format(bytes.Take(header.Split(' ').Length).ToArray()));
            Assert.AreEqual(length, MsgPackReader.Decode(bytes).AsString().Length);
        }

        [TestCase(15, "9f")]
        [TestCase(16, "dc 00 10")]
        [TestCase(65536, "dd 00 01 00 00")]
        public void ArrayHeadersTakeTheirShortestForm(int count, string header)
        {
            var bytes = MsgPackWriter.Encode(MsgValue.Array(Enumerable.Repeat(MsgValue.Nil, count)));
            Assert.AreEqual(header, Hex.Format(bytes.Take(header.Split(' ').Length).ToArray()));
            Assert.AreEqual(count, MsgPackReader.Decode(bytes).Items.Count);
        }

        [Test]
        public void FloatsAreAlwaysFloat64()
        {
            Assert.AreEqual("cb 3f f8 00 00 00 00 00 00", Hex.Format(MsgPackWriter.Encode(MsgValue.From(1.5))));
        }

        [Test]
        public void NonCanonicalFormsAreAccepted()
        {
            // {"seq": 5 as uint32, "t": 1.5 as float32, "ok": true} in a map16 with a str8 key.
            var decoded = MsgPackReader.Decode(Hex.Parse("de 00 03 d9 03 73 65 71 ce 00 00 00 05 a1 74 ca 3f c0 00 00 a2 6f 6b c3"));
            Assert.AreEqual(5, decoded["seq"].AsLong());
            Assert.AreEqual(1.5, decoded["t"].AsDouble());
            Assert.IsTrue(decoded["ok"].AsBool());
            Assert.AreEqual(7, MsgPackReader.Decode(Hex.Parse("d3 00 00 00 00 00 00 00 07")).AsLong(), "int64 for a small value");
        }

        [Test]
        public void LargeUnsignedIntegersSurvive()
        {
            var bytes = Hex.Parse("cf ff ff ff ff ff ff ff ff");
            var value = MsgPackReader.Decode(bytes);
            Assert.AreEqual(ulong.MaxValue, value.AsUInt64());
            Assert.Throws<ProtocolException>(() => value.AsLong());
            Assert.AreEqual(Hex.Format(bytes), Hex.Format(MsgPackWriter.Encode(value)));
        }

        [Test]
        public void BinaryAndExtensionsRoundTrip()
        {
            var value = MsgValue.Array(MsgValue.FromBinary(new byte[300]), MsgValue.FromExtension(-1, new byte[] { 1, 2, 3, 4 }), MsgValue.FromExtension(5, new byte[3]));
            var bytes = MsgPackWriter.Encode(value);
            Assert.AreEqual("93 c5 01 2c", Hex.Format(bytes.Take(4).ToArray()));
            Assert.AreEqual(value, MsgPackReader.Decode(bytes));
        }

        [TestCase("c1", TestName = "the unused type code")]
        [TestCase("92 01", TestName = "an array shorter than its count")]
        [TestCase("dd ff ff ff ff", TestName = "an array count beyond the bytes left")]
        [TestCase("a5 61 62", TestName = "a string shorter than its length")]
        [TestCase("c6 7f ff ff ff 00", TestName = "a huge binary length")]
        [TestCase("a2 c3 28", TestName = "a string that is not UTF-8")]
        [TestCase("01 02", TestName = "bytes after the value")]
        [TestCase("", TestName = "no bytes at all")]
        public void BrokenBytesAreRefused(string hex)
        {
            Assert.Throws<ProtocolException>(() => MsgPackReader.Decode(Hex.Parse(hex)));
        }

        [Test]
        public void DeepNestingIsRefused()
        {
            var bytes = Enumerable.Repeat((byte)0x91, MsgPackReader.MaxDepth + 2).Concat(new byte[] { 0xc0 }).ToArray();
            Assert.Throws<ProtocolException>(() => MsgPackReader.Decode(bytes));
        }

        [Test]
        public void FloatArraysAreLittleEndianFloat32RowMajor()
        {
            var array = new FloatArray(new[] { 2, 3 }, new[] { 0f, 1f, 2f, 3f, 4f, 5.5f });
            var value = array.ToValue();
            var data = value["data"].AsBytes();
            Assert.AreEqual("00 00 b0 40", Hex.Format(data.Skip(20).ToArray()), "5.5f, little-endian");
            var back = FloatArray.FromValue(value, "test");
            CollectionAssert.AreEqual(new[] { 2, 3 }, back.Shape);
            Assert.AreEqual(5.5f, back[1, 2]);
        }

        [Test]
        public void FloatArraysWithTheWrongByteCountAreRefused()
        {
            var value = MsgValue.Map().Add("shape", MsgValue.Integers(new[] { 2, 3 })).Add("data", MsgValue.FromBinary(new byte[20])).Build();
            var error = Assert.Throws<ProtocolException>(() => FloatArray.FromValue(value, "root"));
            StringAssert.Contains("root", error.Message);
        }

        [Test]
        public void MessagesWithMissingOrMistypedFieldsNameThem()
        {
            var noSeq = MsgValue.Map().Add("type", "pong").Add("time", 1.0).Add("server_time", 2.0).Build();
            StringAssert.Contains("seq", Assert.Throws<ProtocolException>(() => MessageCodec.FromValue(noSeq)).Message);
            var textSeq = MsgValue.Map().Add("type", "pong").Add("seq", "one").Add("time", 1.0).Add("server_time", 2.0).Build();
            StringAssert.Contains("pong.seq", Assert.Throws<ProtocolException>(() => MessageCodec.FromValue(textSeq)).Message);
        }

        [Test]
        public void UnknownTypesAndFieldsAreIgnored()
        {
            var newer = MsgValue.Map().Add("type", "pong").Add("seq", 3).Add("time", 1.0).Add("server_time", 2.0).Add("added_in_1_3", true).Build();
            Assert.AreEqual(3, ((Pong)MessageCodec.FromValue(newer)).Seq);
            var unknown = MessageCodec.FromValue(MsgValue.Map().Add("type", "hint").Build());
            Assert.IsInstanceOf<UnknownMessage>(unknown);
            Assert.AreEqual("hint", unknown.Type);
        }

        [Test]
        public void FramesWithInconsistentShapesAreRefused()
        {
            var frames = (Frames)MessageCodec.Decode(Hex.Parse(VectorBytes("frames")));
            frames.Root = FloatArray.Zeros(frames.Count, 2);
            StringAssert.Contains("frames.root", Assert.Throws<ProtocolException>(() => MessageCodec.Decode(MessageCodec.Encode(frames))).Message);
        }

        [TestCase("1.0", ExpectedResult = true)]
        [TestCase("1.7", ExpectedResult = true)]
        [TestCase("2.0", ExpectedResult = false)]
        [TestCase("1", ExpectedResult = false)]
        [TestCase("one.zero", ExpectedResult = false)]
        public bool VersionsWithTheSameMajorAreCompatible(string version)
        {
            return ProtocolVersion.IsCompatible(version);
        }

        [Test]
        public void MergingFeelChangesKeepsOtherSkillsSpeeds()
        {
            var before = Json.Parse("{\"apply_frames\": 12, \"speeds\": {\"dribble\": [1.0, 5.0], \"move\": [1.0, 7.0]}}");
            var merged = before.MergedWith(Json.Parse("{\"speeds\": {\"move\": [1.5, 7.5]}, \"hfte_bias\": 0.6}"));
            Assert.AreEqual("{\"apply_frames\": 12, \"speeds\": {\"dribble\": [1.0, 5.0], \"move\": [1.5, 7.5]}, \"hfte_bias\": 0.6}", Json.Write(merged));
        }

        static string VectorBytes(string name)
        {
            return Json.Parse(System.IO.File.ReadAllText(RepositoryPaths.Vector(name)))["msgpack_hex"].AsString();
        }
    }
}
