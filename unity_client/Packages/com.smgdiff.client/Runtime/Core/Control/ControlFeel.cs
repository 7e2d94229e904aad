using System;
using System.Collections.Generic;
using System.Linq;
using System.Reflection;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Core.Control
{
    /// <summary>
    /// The client's mirror of the server's ControlFeel (python_server/src/smgdiff/control/feel.py):
    /// the same fields with the same defaults; what each accepts is the server's FeelSchema. Unity serializes it inside a ScriptableObject; the
    /// client reads it from `welcome.feel` / `configured.feel` and sends ChangesFrom as `config.feel`.
    /// Each field's wire name sits in its FeelField attribute, so reading, writing and diffing walk
    /// one list and a new field is one declaration.
    /// </summary>
    [Serializable]
    public class ControlFeel
    {
        public const string SpeedsWireName = "speeds";

        // Ranges, units and help are not written here: they are the server's (FeelSchema, from
        // welcome.feel_schema or the generated BuiltinFeelSchema). Defaults stay, because Unity
        // serializes a new preset from them; tests/test_unity_project.py checks them against feel.py.
        // The per-skill speeds come from the built-in schema, which names every skill.

        /// <summary>Per skill, (slowest, fastest) speed in m/s for the lightest and the fullest press.</summary>
        public List<SkillSpeeds> Speeds = DefaultSpeeds();

        [FeelField("intensity_curve")]
        public double IntensityCurve = 1.5;

        [FeelField("intensity_deadzone")]
        public double IntensityDeadzone = 0.05;

        [FeelField("acceleration")]
        public double Acceleration = 4.5;

        [FeelField("deceleration")]
        public double Deceleration = 6.5;

        [FeelField("turn_rate")]
        public double TurnRate = 4.0;

        [FeelField("waypoint_horizon")]
        public double WaypointHorizon = 1.5;

        [FeelField("hfte_bias")]
        public double HfteBias = 0.4;

        [FeelField("hfte_heading_exponent")]
        public double HfteHeadingExponent = 2.2;

        [FeelField("apply_frames")]
        public int ApplyFrames = 15;

        [FeelField("regenerate_angle")]
        public double RegenerateAngle = 0.8;

        [FeelField("regenerate_intensity")]
        public double RegenerateIntensity = 0.4;

        [FeelField("skill_switch")]
        public string SkillSwitch = "immediate";

        [FeelField("shot_brake")]
        public double ShotBrake = 1.0;

        [FeelField("shot_strike_speed")]
        public double ShotStrikeSpeed = 0.35;

        [FeelField("ball_return")]
        public string BallReturn = "off";

        [FeelField("ball_return_delay")]
        public double BallReturnDelay = 1.0;

        /// <summary>The server's default speeds, every skill's: the built-in schema's `speeds` default (from the skill table).</summary>
        public static List<SkillSpeeds> DefaultSpeeds() =>
            FeelSchema.Builtin.Find(SpeedsWireName).Default.Entries
                .Select(entry => new SkillSpeeds(entry.Key.AsString(), entry.Value.Items[0].AsDouble(), entry.Value.Items[1].AsDouble()))
                .ToList();

        /// <summary>The scalar fields with their attributes, in declaration order.</summary>
        public static readonly IReadOnlyList<KeyValuePair<FieldInfo, FeelFieldAttribute>> Fields =
            typeof(ControlFeel).GetFields(BindingFlags.Public | BindingFlags.Instance)
                .Select(field => new KeyValuePair<FieldInfo, FeelFieldAttribute>(field, field.GetCustomAttribute<FeelFieldAttribute>()))
                .Where(pair => pair.Value != null)
                .OrderBy(pair => pair.Key.MetadataToken)
                .ToList();

        public ControlFeel Clone()
        {
            var copy = (ControlFeel)MemberwiseClone();
            copy.Speeds = Speeds.Select(s => new SkillSpeeds(s.Skill, s.Slowest, s.Fastest)).ToList();
            return copy;
        }

        /// <summary>Every field, as `hello.feel` carries it.</summary>
        public MsgValue ToValue() => ChangesFrom(null);

        /// <summary>
        /// The fields that differ from `before` (all of them when it is null) as `config.feel`
        /// wants them: `speeds` names only the skills whose range changed. Empty when nothing did.
        /// </summary>
        public MsgValue ChangesFrom(ControlFeel before)
        {
            var changes = MsgValue.Map();
            var speeds = MsgValue.Map();
            bool speedsChanged = false;
            foreach (SkillSpeeds entry in Speeds)
            {
                SkillSpeeds old = before?.SpeedsOf(entry.Skill);
                if (old != null && old.Slowest == entry.Slowest && old.Fastest == entry.Fastest) continue;
                speeds.Add(entry.Skill, MsgValue.Array(MsgValue.From(entry.Slowest), MsgValue.From(entry.Fastest)));
                speedsChanged = true;
            }
            if (speedsChanged) changes.Add(SpeedsWireName, speeds.Build());
            foreach (var pair in Fields)
            {
                object value = pair.Key.GetValue(this);
                if (before == null || !value.Equals(pair.Key.GetValue(before)))
                    changes.Add(pair.Value.WireName, WireValue(value));
            }
            return changes.Build();
        }

        /// <summary>
        /// Takes the values of a feel map from the server (`welcome.feel`, `configured.feel`).
        /// Keys this client does not know are skipped: a newer server may add fields.
        /// </summary>
        public void ReadFrom(MsgValue map)
        {
            if (map.TryGet(SpeedsWireName, out MsgValue speeds))
                foreach (var entry in speeds.Entries)
                    SetSpeeds(entry.Key.AsString(), entry.Value.Items[0].AsDouble(), entry.Value.Items[1].AsDouble());
            foreach (var pair in Fields)
            {
                if (!map.TryGet(pair.Value.WireName, out MsgValue value) || value.IsNil) continue;
                Type type = pair.Key.FieldType;
                object read = type == typeof(string) ? value.AsString()
                    : type == typeof(int) ? (int)Math.Round(value.AsDouble())
                    : (object)value.AsDouble();
                pair.Key.SetValue(this, read);
            }
        }

        public SkillSpeeds SpeedsOf(string skill) => Speeds.FirstOrDefault(s => s.Skill == skill);

        void SetSpeeds(string skill, double slowest, double fastest)
        {
            SkillSpeeds entry = SpeedsOf(skill);
            if (entry == null) Speeds.Add(new SkillSpeeds(skill, slowest, fastest));
            else
            {
                entry.Slowest = slowest;
                entry.Fastest = fastest;
            }
        }

        // Integers travel as msgpack integers (apply_frames), every other number as a float.
        static MsgValue WireValue(object value)
        {
            if (value is int integer) return MsgValue.From((long)integer);
            if (value is string text) return MsgValue.From(text);
            return MsgValue.From((double)value);
        }
    }
}
