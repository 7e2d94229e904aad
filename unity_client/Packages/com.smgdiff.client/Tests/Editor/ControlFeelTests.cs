using System.Linq;
using NUnit.Framework;
using SMGDiff.Core.Control;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    [TestFixture]
    public class ControlFeelTests
    {
        // The field set of python_server/src/smgdiff/control/feel.py, in its order.
        static readonly string[] ServerFields =
        {
            "speeds", "intensity_curve", "intensity_deadzone", "acceleration", "deceleration", "turn_rate",
            "waypoint_horizon", "hfte_bias", "hfte_heading_exponent", "apply_frames", "regenerate_angle",
            "regenerate_intensity", "skill_switch", "shot_brake", "shot_strike_speed", "ball_return", "ball_return_delay",
        };

        static string[] Keys(MsgValue map) => map.Entries.Select(entry => entry.Key.AsString()).ToArray();

        [Test]
        public void TheFullMapHasEveryServerFieldInOrder()
        {
            MsgValue map = new ControlFeel().ToValue();
            CollectionAssert.AreEqual(ServerFields, Keys(map));
            Assert.AreEqual(MsgKind.Integer, map["apply_frames"].Kind, "apply_frames is an int on the server");
            Assert.AreEqual(MsgKind.Float, map["hfte_bias"].Kind);
            Assert.AreEqual(6, map["speeds"].Entries.Count);
            Assert.AreEqual(5.5, map["speeds"]["dribble"].Items[1].AsDouble());
        }

        [Test]
        public void NoChangesIsAnEmptyMap()
        {
            var feel = new ControlFeel();
            Assert.AreEqual(0, feel.ChangesFrom(feel.Clone()).Entries.Count);
        }

        [Test]
        public void ChangesNameOnlyWhatChanged()
        {
            var before = new ControlFeel();
            ControlFeel after = before.Clone();
            after.HfteBias = 0.6;
            after.ApplyFrames = 8;
            after.SpeedsOf("dribble").Fastest = 6.0;

            MsgValue changes = after.ChangesFrom(before);
            CollectionAssert.AreEqual(new[] { "speeds", "hfte_bias", "apply_frames" }, Keys(changes));
            CollectionAssert.AreEqual(new[] { "dribble" }, Keys(changes["speeds"]), "speeds may name only the skills it changes");
            Assert.AreEqual(6.0, changes["speeds"]["dribble"].Items[1].AsDouble());
            Assert.AreEqual(8, changes["apply_frames"].AsLong());
        }

        [Test]
        public void CloneDoesNotShareSpeeds()
        {
            var feel = new ControlFeel();
            ControlFeel copy = feel.Clone();
            copy.SpeedsOf("move").Fastest = 9;
            Assert.AreEqual(7.0, feel.SpeedsOf("move").Fastest);
        }

        // welcome.feel as the server writes it: ints where Python has ints, arrays for the tuples,
        // and perhaps fields a newer server added.
        [Test]
        public void ReadsTheServersFeelAndSkipsUnknownFields()
        {
            MsgValue speeds = MsgValue.Map()
                .Add("dribble", MsgValue.Array(MsgValue.From(2L), MsgValue.From(4.5)))
                .Add("header", MsgValue.Array(MsgValue.From(1.0), MsgValue.From(3.0)))
                .Build();
            MsgValue map = MsgValue.Map().Add("speeds", speeds).Add("turn_rate", 3L).Add("apply_frames", 10L)
                .Add("skill_switch", "next").Add("future_field", 1.0).Build();

            var feel = new ControlFeel();
            feel.ReadFrom(map);
            Assert.AreEqual(2.0, feel.SpeedsOf("dribble").Slowest);
            Assert.AreEqual(3.0, feel.SpeedsOf("header").Fastest, "a skill this client has no default for is kept");
            Assert.AreEqual(3.0, feel.TurnRate);
            Assert.AreEqual(10, feel.ApplyFrames);
            Assert.AreEqual("next", feel.SkillSwitch);
            Assert.AreEqual(0.4, feel.HfteBias, "fields the map leaves out keep their values");
        }

        [Test]
        public void WritingThenReadingGivesTheSameFeel()
        {
            var feel = new ControlFeel { Acceleration = 7.25, SkillSwitch = "next" };
            feel.SpeedsOf("trick").Slowest = 0.5;
            var copy = new ControlFeel();
            copy.ReadFrom(feel.ToValue());
            Assert.AreEqual(0, copy.ChangesFrom(feel).Entries.Count);
        }
    }
}
