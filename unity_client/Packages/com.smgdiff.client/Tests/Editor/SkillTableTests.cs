using System.IO;
using System.Linq;
using NUnit.Framework;
using SMGDiff.Core.Control;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    /// <summary>The server's skill table: read from welcome, built in, and what the client falls back on.</summary>
    [TestFixture]
    public class SkillTableTests
    {
        static string Described(SkillTable table) =>
            string.Join("; ", table.Skills.Select(s => s.Index + " " + s.Name + " " + s.Display + " " + s.OnBall + " " + s.Input + " " + s.TapSeconds));

        static Welcome VectorWelcome()
        {
            var vector = Json.Parse(File.ReadAllText(RepositoryPaths.Vector("welcome")));
            return (Welcome)MessageCodec.Decode(Hex.Parse(vector["msgpack_hex"].AsString()));
        }

        [Test]
        public void TheBuiltinTableIsTheOneTheServerSendsInWelcome()
        {
            Welcome welcome = VectorWelcome();
            Assert.IsNotNull(welcome.SkillTable, "a 1.2 server sends skill_table");
            Assert.AreEqual(Described(SkillTable.Builtin), Described(SkillTable.FromWelcome(welcome)));
            CollectionAssert.AreEqual(welcome.Skills, SkillTable.Builtin.Skills.Select(skill => skill.Name));
        }

        [Test]
        public void TheClientsDefaultSpeedsNameEverySkillOfTheTable()
        {
            CollectionAssert.AreEqual(SkillTable.Builtin.Skills.Select(skill => skill.Name),
                                      ControlFeel.DefaultSpeeds().Select(speeds => speeds.Skill));
        }

        [Test]
        public void AnOlderServerGetsTheBuiltinEntriesOfTheSkillsItOffers()
        {
            Welcome welcome = VectorWelcome();
            welcome.SkillTable = null;
            welcome.Skills = new[] { "stand", "shoot", "volley" };
            SkillTable table = SkillTable.FromWelcome(welcome);
            Assert.AreEqual("0 stand Stand True Idle 0; 1 shoot Shoot True Tap " + SkillTable.Builtin.Find("shoot").TapSeconds +
                            "; 2 volley volley True Unknown 0", Described(table), "each at its place in welcome.skills; an unknown name has no input");
            Assert.IsNull(table.Run(true), "no run offered: the mapper falls back to the first skill");
        }

        [Test]
        public void ATableThatDisagreesWithTheSkillsIsRefused()
        {
            Welcome welcome = VectorWelcome();
            welcome.Skills = welcome.Skills.Reverse().ToArray();
            var error = Assert.Throws<ProtocolException>(() => SkillTable.FromWelcome(welcome));
            StringAssert.Contains("same skills in the same order", error.Message);
        }

        [TestCase("{\"not\": \"an array\"}", "expected an array")]
        [TestCase("[{\"name\": \"a\", \"index\": 1, \"on_ball\": true, \"input\": \"idle\"}]", "index 1 is not its place 0")]
        [TestCase("[{\"name\": \"a\", \"index\": 0, \"on_ball\": true, \"input\": \"tap\"}]", "tap_seconds")]
        [TestCase("[{\"name\": \"a\", \"index\": 0, \"on_ball\": true, \"input\": \"tap\", \"tap_seconds\": 0.0}]", "must be above 0")]
        [TestCase("[{\"name\": \"a\", \"index\": 0, \"input\": \"run\"}]", "on_ball")]
        public void AMalformedTableIsAProtocolErrorThatSaysWhere(string json, string expected)
        {
            var error = Assert.Throws<ProtocolException>(() => SkillTable.FromValue(Json.Parse(json)));
            StringAssert.Contains(expected, error.Message);
        }

        [Test]
        public void UnknownKeysAndInputsAreIgnored()
        {
            SkillTable table = SkillTable.FromValue(Json.Parse(
                "[{\"name\": \"a\", \"index\": 0, \"on_ball\": false, \"input\": \"hold\", \"colour\": \"red\"}]"));
            Assert.AreEqual(SkillInput.Unknown, table.Skills[0].Input);
            Assert.AreEqual("hold", table.Skills[0].InputName);
            Assert.AreEqual("a", table.Skills[0].Display, "no display name: the name");
            CollectionAssert.IsEmpty(table.Tapped);
        }
    }
}
