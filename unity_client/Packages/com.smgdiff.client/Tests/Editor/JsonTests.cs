using System;
using NUnit.Framework;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    [TestFixture]
    public class JsonTests
    {
        [Test]
        public void NumbersWithAPointOrExponentAreFloats()
        {
            var value = Json.Parse("[1, 1.0, -2e-3, 1E5, 9223372036854775807, 18446744073709551615]");
            Assert.AreEqual(MsgKind.Integer, value.Items[0].Kind);
            Assert.AreEqual(MsgKind.Float, value.Items[1].Kind);
            Assert.AreEqual(-0.002, value.Items[2].AsDouble());
            Assert.AreEqual(MsgKind.Float, value.Items[3].Kind);
            Assert.AreEqual(long.MaxValue, value.Items[4].AsLong());
            Assert.AreEqual(ulong.MaxValue, value.Items[5].AsUInt64());
        }

        [Test]
        public void ObjectsKeepTheirKeyOrder()
        {
            var value = Json.Parse("{\"z\": 1, \"a\": {\"y\": null, \"b\": [true, false]}}");
            Assert.AreEqual("z", value.Entries[0].Key.AsString());
            Assert.AreEqual("{\"z\": 1, \"a\": {\"y\": null, \"b\": [true, false]}}", Json.Write(value));
        }

        [TestCase(0.1)]
        [TestCase(1.0 / 3.0)]
        [TestCase(2.0)]
        [TestCase(-1e-300)]
        [TestCase(1e21)]
        public void FloatsRoundTripAndStayFloats(double number)
        {
            var text = Json.Write(MsgValue.From(number));
            var back = Json.Parse(text);
            Assert.AreEqual(MsgKind.Float, back.Kind, text);
            Assert.AreEqual(number, back.AsDouble(), text);
        }

        [Test]
        public void StringsAreEscaped()
        {
            var text = "quote \" slash \\ newline \n tab \t bell \u0007 é";
            var written = Json.Write(MsgValue.From(text));
            Assert.AreEqual(-1, written.IndexOf('\n'), "one line");
            Assert.AreEqual(text, Json.Parse(written).AsString());
            Assert.AreEqual("A/", Json.Parse("\"\\u0041\\/\"").AsString());
        }

        [Test]
        public void NaNAndBinaryHaveNoJson()
        {
            Assert.Throws<ArgumentException>(() => Json.Write(MsgValue.From(double.NaN)));
            Assert.Throws<ArgumentException>(() => Json.Write(MsgValue.FromBinary(new byte[1])));
        }

        [TestCase("{\"a\": 1,}")]
        [TestCase("[1 2]")]
        [TestCase("{\"a\" 1}")]
        [TestCase("\"open")]
        [TestCase("tru")]
        [TestCase("1 2")]
        [TestCase("NaN")]
        public void BrokenJsonIsRefused(string text)
        {
            Assert.Throws<FormatException>(() => Json.Parse(text));
        }
    }
}
