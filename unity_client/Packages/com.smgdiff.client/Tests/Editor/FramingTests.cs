using System.Collections.Generic;
using System.Linq;
using NUnit.Framework;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    [TestFixture]
    public class FramingTests
    {
        // Three messages, one larger than the reader's first buffer so that it must grow.
        static List<byte[]> Messages()
        {
            var big = MsgValue.Map().Add("type", "frames").Add("data", MsgValue.FromBinary(Enumerable.Range(0, 5000).Select(i => (byte)i).ToArray())).Build();
            return new List<byte[]>
            {
                MessageCodec.Encode(new Ping { Seq = 1, Time = 0.5 }),
                MsgPackWriter.Encode(big),
                MessageCodec.Encode(new Bye()),
            };
        }

        static byte[] Stream(List<byte[]> messages) { return messages.SelectMany(Framing.Frame).ToArray(); }

        static List<byte[]> Feed(FrameReader reader, byte[] stream, params int[] cuts)
        {
            var received = new List<byte[]>();
            int start = 0;
            foreach (var cut in cuts.Concat(new[] { stream.Length }))
            {
                received.AddRange(reader.Append(stream, start, cut - start));
                start = cut;
            }
            return received;
        }

        static bool SameMessages(List<byte[]> expected, List<byte[]> received)
        {
            return expected.Count == received.Count && expected.Zip(received, (a, b) => a.SequenceEqual(b)).All(same => same);
        }

        [Test]
        public void AStreamSplitAtEveryByteGivesTheSameMessages()
        {
            var messages = Messages();
            var stream = Stream(messages);
            for (int cut = 1; cut < stream.Length; cut++)
            {
                var reader = new FrameReader(1 << 20);
                Assert.IsTrue(SameMessages(messages, Feed(reader, stream, cut)), "split at byte " + cut);
                Assert.AreEqual(0, reader.Pending);
            }
        }

        [Test]
        public void AStreamInThreeReadsAroundEachPrefix()
        {
            var messages = Messages();
            var stream = Stream(messages);
            int second = Framing.HeaderBytes + messages[0].Length;
            int third = second + Framing.HeaderBytes + messages[1].Length;
            for (int before = 1; before <= Framing.HeaderBytes; before++)
            {
                Assert.IsTrue(SameMessages(messages, Feed(new FrameReader(1 << 20), stream, second + before, third + before)), "cut " + before + " bytes into each prefix");
            }
        }

        [Test]
        public void AnIncompleteMessageWaitsForTheRest()
        {
            var framed = Framing.Frame(MessageCodec.Encode(new Bye()));
            var reader = new FrameReader(64);
            Assert.AreEqual(0, reader.Append(framed, 0, framed.Length - 1).Count);
            Assert.AreEqual(framed.Length - 1, reader.Pending);
            Assert.AreEqual(1, reader.Append(framed, framed.Length - 1, 1).Count);
        }

        [Test]
        public void AMessageAtTheLimitPassesAndOneByteMoreBreaks()
        {
            var atLimit = Framing.Frame(new byte[] { 0xc0, 0xc0, 0xc0 });
            Assert.AreEqual(1, new FrameReader(3).Append(atLimit, 0, atLimit.Length).Count);
            Assert.Throws<ProtocolException>(() => new FrameReader(2).Append(atLimit, 0, atLimit.Length));
        }

        [Test]
        public void EmptyMessagesCannotBeFramed()
        {
            Assert.Throws<System.ArgumentException>(() => Framing.Frame(new byte[0]));
        }
    }
}
