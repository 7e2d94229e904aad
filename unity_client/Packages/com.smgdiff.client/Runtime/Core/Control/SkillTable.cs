using System.Collections.Generic;
using System.Linq;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Core.Control
{
    /// <summary>How a player asks for a skill (the skill table's "input").</summary>
    public enum SkillInput { Idle, Run, Tap, Unknown }

    /// <summary>One entry of `welcome.skill_table`: a skill as the server describes it.</summary>
    public sealed class SkillSpec
    {
        /// <summary>The name `control.skill` carries.</summary>
        public string Name;
        /// <summary>Its place in `welcome.skills`: the bit of DeviceState.SkillButtons that is its button.</summary>
        public int Index;
        /// <summary>How to name it to a player.</summary>
        public string Display = "";
        /// <summary>False: the server plays it off the ball.</summary>
        public bool OnBall;
        public SkillInput Input;
        /// <summary>The table's "input" as written (kept for a kind this client does not know).</summary>
        public string InputName;
        /// <summary>How long a tap plays it (Tap only), seconds; it goes on while the button is held.</summary>
        public float TapSeconds;
    }

    /// <summary>
    /// The server's skills and how each is played (PROTOCOL.md, "The skill table"). The client
    /// knows no skill by name: it takes them from `welcome.skill_table`, and from a server that
    /// sends none (1.0, 1.1) from <see cref="Builtin"/> restricted to `welcome.skills`. Builtin is
    /// generated from the server's table (tools/builtins.py) and checked against it in CI.
    /// </summary>
    public sealed class SkillTable
    {
        readonly List<SkillSpec> skills;

        SkillTable(List<SkillSpec> skills) { this.skills = skills; }

        public IReadOnlyList<SkillSpec> Skills => skills;

        /// <summary>The table of the server this client was built with.</summary>
        public static SkillTable Builtin { get; } = FromValue(Json.Parse(BuiltinSkillTable.Json));

        /// <summary>The skills a welcome's session plays: its table, or the built-in entries of the skills it offers.</summary>
        public static SkillTable FromWelcome(Welcome welcome)
        {
            if (welcome.SkillTable == null) return Builtin.Only(welcome.Skills);
            SkillTable table = FromValue(welcome.SkillTable);
            if (!table.skills.Select(skill => skill.Name).SequenceEqual(welcome.Skills))
                throw new ProtocolException("welcome.skill_table names " + string.Join(", ", table.skills.Select(skill => skill.Name)) +
                                            ", welcome.skills " + string.Join(", ", welcome.Skills) + ": they must be the same skills in the same order");
            return table;
        }

        /// <summary>The entries named in `offered`, each at its place there; names this table lacks are skills without an input.</summary>
        public SkillTable Only(IList<string> offered)
        {
            var kept = new List<SkillSpec>();
            for (int index = 0; index < offered.Count; index++)
            {
                SkillSpec known = Find(offered[index]);
                kept.Add(new SkillSpec
                {
                    Name = offered[index], Index = index, Display = known?.Display ?? offered[index], OnBall = known?.OnBall ?? true,
                    Input = known?.Input ?? SkillInput.Unknown, InputName = known?.InputName ?? "", TapSeconds = known?.TapSeconds ?? 0f,
                });
            }
            return new SkillTable(kept);
        }

        /// <summary>The skill named `name`, or null.</summary>
        public SkillSpec Find(string name) => skills.FirstOrDefault(skill => skill.Name == name);

        /// <summary>What no input plays; null when the table has no idle skill.</summary>
        public SkillSpec Idle => skills.FirstOrDefault(skill => skill.Input == SkillInput.Idle);

        /// <summary>What a pressed direction plays on the ball (onBall) or off it; null when there is none.</summary>
        public SkillSpec Run(bool onBall) => skills.FirstOrDefault(skill => skill.Input == SkillInput.Run && skill.OnBall == onBall);

        /// <summary>The skills a button plays, in index order.</summary>
        public IEnumerable<SkillSpec> Tapped => skills.Where(skill => skill.Input == SkillInput.Tap);

        /// <summary>Reads `welcome.skill_table` (an array of maps); a malformed one is a ProtocolException naming the entry.</summary>
        public static SkillTable FromValue(MsgValue array)
        {
            if (array == null || array.Kind != MsgKind.Array)
                throw new ProtocolException("welcome.skill_table: expected an array of maps");
            var read = new List<SkillSpec>();
            for (int i = 0; i < array.Items.Count; i++)
            {
                MsgValue entry = array.Items[i];
                string where = "welcome.skill_table[" + i + "]";
                if (entry.Kind != MsgKind.Map) throw new ProtocolException(where + ": expected a map");
                var fields = new MessageFields(entry, where);
                var spec = new SkillSpec
                {
                    Name = fields.String("name"),
                    Index = fields.Int("index"),
                    Display = fields.OptionalString("display") ?? fields.String("name"),
                    OnBall = fields.Bool("on_ball"),
                    InputName = fields.String("input"),
                };
                if (spec.Index != i) throw new ProtocolException(where + " (" + spec.Name + "): index " + spec.Index + " is not its place " + i);
                spec.Input = InputOf(spec.InputName);
                if (spec.Input == SkillInput.Tap)
                {
                    spec.TapSeconds = (float)fields.Double("tap_seconds");
                    if (!(spec.TapSeconds > 0f)) throw new ProtocolException(where + " (" + spec.Name + "): tap_seconds must be above 0, got " + spec.TapSeconds);
                }
                read.Add(spec);
            }
            if (read.Count > DeviceState.MaxSkills)
                throw new ProtocolException("welcome.skill_table: " + read.Count + " skills, this client has buttons for at most " + DeviceState.MaxSkills);
            return new SkillTable(read);
        }

        static SkillInput InputOf(string input)
        {
            switch (input)
            {
                case "idle": return SkillInput.Idle;
                case "run": return SkillInput.Run;
                case "tap": return SkillInput.Tap;
                default: return SkillInput.Unknown;
            }
        }
    }
}
