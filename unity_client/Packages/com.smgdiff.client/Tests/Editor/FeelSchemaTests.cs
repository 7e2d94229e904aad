using System.Collections.Generic;
using System.IO;
using System.Linq;
using NUnit.Framework;
using SMGDiff.Core.Control;
using SMGDiff.Core.Protocol;
using SMGDiff.Core.Session;

namespace SMGDiff.Tests
{
    /// <summary>The server's feel schema: read from welcome, built in, and applied to what the client sends.</summary>
    [TestFixture]
    public class FeelSchemaTests
    {
        static MsgValue Feel(string json) => Json.Parse(json);

        static string Written(MsgValue value) => Json.Write(value);

        [Test]
        public void TheBuiltinSchemaIsTheOneTheServerSendsInWelcome()
        {
            var vector = Json.Parse(File.ReadAllText(RepositoryPaths.Vector("welcome")));
            var welcome = (Welcome)MessageCodec.Decode(Hex.Parse(vector["msgpack_hex"].AsString()));
            Assert.IsNotNull(welcome.FeelSchema, "a 1.1 server sends feel_schema");
            FeelSchema sent = FeelSchema.FromValue(welcome.FeelSchema);
            CollectionAssert.AreEqual(sent.Fields.Select(f => f.Name + " " + f.TypeName + " " + f.RangeText() + " " + f.Help),
                                      FeelSchema.Builtin.Fields.Select(f => f.Name + " " + f.TypeName + " " + f.RangeText() + " " + f.Help));
        }

        [Test]
        public void EveryFieldOfTheClientsFeelIsInTheSchemaWithHelpAndARange()
        {
            var names = new ControlFeel().ToValue().Entries.Select(entry => entry.Key.AsString()).ToArray();
            CollectionAssert.AreEqual(names, FeelSchema.Builtin.Fields.Select(field => field.Name), "same fields, same order");
            foreach (FeelFieldSpec field in FeelSchema.Builtin.Fields)
            {
                Assert.That(field.Help, Is.Not.Null.And.Not.Empty, field.Name);
                if (field.Kind == FeelFieldKind.Str) Assert.That(field.Options, Has.Length.GreaterThan(1), field.Name);
                else Assert.Less(field.Min, field.Max, field.Name);
            }
        }

        [Test]
        public void TheSchemasDefaultsAreTheClientsDefaults()
        {
            var fromSchema = new ControlFeel { HfteBias = 0.9, SkillSwitch = "next" };
            fromSchema.SpeedsOf("move").Fastest = 9.0;
            fromSchema.ReadFrom(FeelSchema.Builtin.Defaults());
            Assert.AreEqual("{}", Written(fromSchema.ChangesFrom(new ControlFeel())), "a new preset starts at the server's defaults");
        }

        [Test]
        public void TheDefaultPresetNeedsNoAdjustment()
        {
            var notes = new List<string>();
            MsgValue preset = new ControlFeel().ToValue();
            Assert.AreEqual(Written(preset), Written(FeelSchema.Builtin.Conform(preset, notes)));
            CollectionAssert.IsEmpty(notes);
        }

        [TestCase("{\"hfte_bias\": 3.5}", "{\"hfte_bias\": 2.0}", "hfte_bias: 3.5 is outside 0.05-2; sent 2")]
        [TestCase("{\"acceleration\": 0.1}", "{\"acceleration\": 0.5}", "acceleration: 0.1 is outside 0.5-20 m/s^2; sent 0.5")]
        [TestCase("{\"apply_frames\": 100}", "{\"apply_frames\": 30}", "apply_frames: 100 is outside 4-30 frames; sent 30")]
        [TestCase("{\"apply_frames\": 12.4}", "{\"apply_frames\": 12}", "apply_frames: 12.4 is outside 4-30 frames; sent 12")]
        [TestCase("{\"bounce\": 2.0, \"turn_rate\": 3.0}", "{\"turn_rate\": 3.0}", "bounce: the server has no such feel field; not sent")]
        [TestCase("{\"skill_switch\": \"sometimes\"}", "{}", "skill_switch: \"sometimes\" is not immediate or next; not sent")]
        [TestCase("{\"speeds\": {\"move\": [5.0, 1.0]}}", "{\"speeds\": {\"move\": [1.0, 1.0]}}",
                  "speeds.move: [5, 1] must lie in 0-12 m/s with slowest <= fastest; sent [1, 1]")]
        [TestCase("{\"speeds\": {\"header\": [1.0, 2.0], \"dribble\": [1.0, 20.0]}}", "{\"speeds\": {\"dribble\": [1.0, 12.0]}}",
                  "speeds.header: the server has no such skill; not sent")]
        public void APresetIsMadeAcceptableAndEveryChangeIsSaid(string sent, string conformed, string firstNote)
        {
            var notes = new List<string>();
            Assert.AreEqual(conformed, Written(FeelSchema.Builtin.Conform(Feel(sent), notes)));
            Assert.That(notes, Has.Count.GreaterThan(0));
            Assert.AreEqual(firstNote, notes[0]);
        }

        [Test]
        public void AMalformedSchemaIsRefusedWithTheEntryNamed()
        {
            var error = Assert.Throws<ProtocolException>(() => FeelSchema.FromValue(Feel("[{\"name\": \"a\", \"type\": \"float\", \"min\": 2.0}]")));
            StringAssert.Contains("welcome.feel_schema[0]", error.Message);
            StringAssert.Contains("max", error.Message);
            Assert.Throws<ProtocolException>(() => FeelSchema.FromValue(Feel("[{\"name\": \"a\", \"type\": \"int\", \"min\": 3.0, \"max\": 1.0}]")));
        }

        [Test]
        public void AFieldOfAKindThisClientDoesNotKnowIsListedButNotSent()
        {
            var schema = FeelSchema.FromValue(Feel("[{\"name\": \"curve\", \"type\": \"spline\", \"help\": \"a curve\"}]"));
            Assert.AreEqual(FeelFieldKind.Unknown, schema.Find("curve").Kind);
            var notes = new List<string>();
            Assert.AreEqual("{}", Written(schema.Conform(Feel("{\"curve\": [1.0, 2.0]}"), notes)));
            StringAssert.Contains("type spline", notes[0]);
        }

        [Test]
        public void FeelSyncFollowsTheServersSchema()
        {
            var sync = new FeelSync();
            var welcome = FakeServer.Welcome("s", 1);
            // A server that knows only two fields, with a narrower range than the built-in one.
            welcome.FeelSchema = Feel("[{\"name\": \"turn_rate\", \"type\": \"float\", \"min\": 1.0, \"max\": 5.0, \"help\": \"h\"}," +
                                      " {\"name\": \"apply_frames\", \"type\": \"int\", \"min\": 4.0, \"max\": 30.0, \"help\": \"h\"}]");
            sync.Receive(welcome);
            var edited = new ControlFeel { TurnRate = 8.0, HfteBias = 0.9 };
            Assert.AreEqual("{\"turn_rate\": 5.0}", Written(sync.ChangesFor(edited)));
            CollectionAssert.AreEqual(new[] { "turn_rate: 8 is outside 1-5; sent 5", "hfte_bias: the server has no such feel field; not sent" }, sync.Notes);
            MsgValue hello = sync.HelloFeel(new ControlFeel());
            CollectionAssert.AreEqual(new[] { "turn_rate", "apply_frames" }, hello.Entries.Select(e => e.Key.AsString()));

            sync.Receive(FakeServer.Welcome("s", 1));
            Assert.AreSame(FeelSchema.Builtin, sync.Schema, "a welcome without a schema: the built-in one applies");
        }

        [Test]
        public void TheBuiltinSchemaSaysWhichProtocolVersionAddedEachField()
        {
            Assert.AreEqual("1.0", FeelSchema.Builtin.Find("apply_frames").Since);
            Assert.AreEqual("1.2", FeelSchema.Builtin.Find("ball_return").Since);
            CollectionAssert.AreEqual(new[] { "ball_return", "ball_return_delay" }, FeelSchema.Builtin.NewerThan("1.0"));
            CollectionAssert.AreEqual(new[] { "ball_return", "ball_return_delay" }, FeelSchema.Builtin.NewerThan("1.1"));
            CollectionAssert.IsEmpty(FeelSchema.Builtin.NewerThan("1.2"));
            FeelSchema older = FeelSchema.Builtin.AsOf("1.1");
            Assert.IsNull(older.Find("ball_return"));
            Assert.AreEqual(FeelSchema.Builtin.Fields.Count - 2, older.Fields.Count);
            Assert.AreSame(FeelSchema.Builtin, FeelSchema.Builtin.AsOf("1.2"));
            // A server's schema does not say (its fields are all its own): the first version.
            var sent = FeelSchema.FromValue(Feel("[{\"name\": \"apply_frames\", \"type\": \"int\", \"min\": 4.0, \"max\": 30.0}]"));
            Assert.AreEqual("1.0", sent.Fields[0].Since);
        }

        [TestCase("1.0", false)]
        [TestCase("1.1", false)]
        [TestCase("1.2", true)]
        [TestCase("1.3", true)]
        public void WithoutASchemaInWelcomeTheFieldsNewerThanTheServerAreLeftOutAndSaidSo(string version, bool sent)
        {
            var sync = new FeelSync();
            Welcome welcome = FakeServer.Welcome("s", 1);
            welcome.Version = version;
            sync.Receive(welcome);
            MsgValue changes = sync.ChangesFor(new ControlFeel { BallReturn = "auto", ApplyFrames = 12 });
            Assert.AreEqual(12, changes["apply_frames"].AsLong());
            Assert.AreEqual(sent, changes.TryGet("ball_return", out _), "ball_return is from protocol 1.2");
            if (!sent) CollectionAssert.Contains(sync.Notes, "ball_return: the server has no such feel field; not sent");
            else CollectionAssert.IsEmpty(sync.Notes);
        }

        [TestCase("1.1", "1.2", false)]
        [TestCase("1.2", "1.2", true)]
        [TestCase("1.10", "1.2", true)]
        [TestCase("2.3", "1.2", false)]
        [TestCase("1.x", "1.0", false)]
        public void AVersionHasWhatItsMajorAddedUpToItsMinor(string version, string since, bool has)
        {
            Assert.AreEqual(has, ProtocolVersion.Has(version, since));
        }

        [Test]
        public void AnUnreadableSchemaFallsBackToTheBuiltinOneAndSaysSo()
        {
            var sync = new FeelSync();
            var welcome = FakeServer.Welcome("s", 1);
            welcome.FeelSchema = Feel("{\"not\": \"an array\"}");
            sync.Receive(welcome);
            Assert.AreSame(FeelSchema.Builtin, sync.Schema);
            StringAssert.Contains("could not be read", sync.Notes[0]);
        }
    }
}
