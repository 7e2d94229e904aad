using System;
using System.Collections.Generic;
using System.Globalization;
using System.Linq;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Core.Control
{
    /// <summary>How a feel field's value travels (the schema's "type").</summary>
    public enum FeelFieldKind { Float, Int, Str, Speeds, Unknown }

    /// <summary>One entry of `welcome.feel_schema`: a ControlFeel field as the server describes it.</summary>
    public sealed class FeelFieldSpec
    {
        public string Name;
        public FeelFieldKind Kind;
        /// <summary>The schema's "type" as written (kept for a kind this client does not know).</summary>
        public string TypeName;
        /// <summary>For display ("m/s^2", "s", ...); empty for a plain number or share.</summary>
        public string Unit = "";
        /// <summary>The accepted range, both ends included (Float, Int, and each speed of Speeds).</summary>
        public double Min, Max;
        /// <summary>The accepted values of a Str field; empty otherwise.</summary>
        public string[] Options = new string[0];
        public MsgValue Default;
        public string Help = "";
        /// <summary>
        /// The protocol version that added the field ("since"; the built-in schema carries it, a
        /// server's does not): a server older than it refuses the field. "1.0" when not said.
        /// </summary>
        public string Since = ProtocolVersion.Oldest;
        /// <summary>The schema entry as it was read.</summary>
        public MsgValue Source;

        public bool HasRange => Kind == FeelFieldKind.Float || Kind == FeelFieldKind.Int || Kind == FeelFieldKind.Speeds;

        /// <summary>The value brought into range (an Int also rounded).</summary>
        public double Clamp(double value)
        {
            double inside = Math.Max(Min, Math.Min(Max, value));
            return Kind == FeelFieldKind.Int ? Math.Round(inside) : inside;
        }

        /// <summary>"0.5-20 m/s^2": the range in words, for notes and tooltips.</summary>
        public string RangeText()
        {
            if (Kind == FeelFieldKind.Str) return string.Join(" or ", Options);
            string range = Number(Min) + "-" + Number(Max);
            return Unit.Length > 0 ? range + " " + Unit : range;
        }

        internal static string Number(double value) => value.ToString("0.###", CultureInfo.InvariantCulture);
    }

    /// <summary>
    /// The server's description of its ControlFeel (PROTOCOL.md, "The feel's schema"): which
    /// fields exist, their types, ranges, defaults and help. The client keeps no ranges of its
    /// own: it takes them from `welcome.feel_schema`, and before the first welcome from
    /// <see cref="Builtin"/>, which is generated from the server's definition (tools/feel_schema.py)
    /// and checked against it in CI.
    /// </summary>
    public sealed class FeelSchema
    {
        readonly List<FeelFieldSpec> fields;

        FeelSchema(List<FeelFieldSpec> fields) { this.fields = fields; }

        public IReadOnlyList<FeelFieldSpec> Fields => fields;

        /// <summary>The schema of the server this client was built with, for use before any welcome.</summary>
        public static FeelSchema Builtin { get; } = FromValue(Json.Parse(BuiltinFeelSchema.Json));

        /// <summary>The field named `name`, or null when this schema has none.</summary>
        public FeelFieldSpec Find(string name) => fields.FirstOrDefault(field => field.Name == name);

        /// <summary>
        /// This schema less the fields newer than `version` (by their Since): what a server of that
        /// version knows when it sends no schema of its own (a 1.0 server).
        /// </summary>
        public FeelSchema AsOf(string version)
        {
            List<FeelFieldSpec> known = fields.Where(field => ProtocolVersion.Has(version, field.Since)).ToList();
            return known.Count == fields.Count ? this : new FeelSchema(known);
        }

        /// <summary>The names of the fields `version` does not have (by their Since), in schema order.</summary>
        public IEnumerable<string> NewerThan(string version) => fields.Where(field => !ProtocolVersion.Has(version, field.Since)).Select(field => field.Name);

        /// <summary>The schema in the form of `welcome.feel_schema`, each entry as it was read (for a stand-in server).</summary>
        public MsgValue ToValue() => MsgValue.Array(fields.Select(field => field.Source));

        /// <summary>The server's defaults as a feel map (the form of `welcome.feel`): what "server defaults" means.</summary>
        public MsgValue Defaults()
        {
            var defaults = MsgValue.Map();
            foreach (FeelFieldSpec field in fields)
                if (field.Default != null) defaults.Add(field.Name, field.Default);
            return defaults.Build();
        }

        /// <summary>Reads `welcome.feel_schema` (an array of maps); a malformed one is a ProtocolException naming the entry.</summary>
        public static FeelSchema FromValue(MsgValue array)
        {
            if (array == null || array.Kind != MsgKind.Array)
                throw new ProtocolException("welcome.feel_schema: expected an array of maps");
            var read = new List<FeelFieldSpec>();
            for (int i = 0; i < array.Items.Count; i++)
            {
                MsgValue entry = array.Items[i];
                if (entry.Kind != MsgKind.Map) throw new ProtocolException("welcome.feel_schema[" + i + "]: expected a map");
                var fields = new MessageFields(entry, "welcome.feel_schema[" + i + "]");
                var spec = new FeelFieldSpec
                {
                    Name = fields.String("name"),
                    TypeName = fields.String("type"),
                    Unit = fields.OptionalString("unit") ?? "",
                    Help = fields.OptionalString("help") ?? "",
                    Default = fields.Optional("default"),
                    Since = fields.OptionalString("since") ?? ProtocolVersion.Oldest,
                    Source = entry,
                };
                spec.Kind = KindOf(spec.TypeName);
                if (spec.HasRange)
                {
                    spec.Min = fields.Double("min");
                    spec.Max = fields.Double("max");
                    if (!(spec.Min <= spec.Max))
                        throw new ProtocolException("welcome.feel_schema[" + i + "] (" + spec.Name + "): min " + spec.Min + " is above max " + spec.Max);
                }
                if (spec.Kind == FeelFieldKind.Str) spec.Options = fields.Strings("options");
                read.Add(spec);
            }
            return new FeelSchema(read);
        }

        static FeelFieldKind KindOf(string type)
        {
            switch (type)
            {
                case "float": return FeelFieldKind.Float;
                case "int": return FeelFieldKind.Int;
                case "str": return FeelFieldKind.Str;
                case "speeds": return FeelFieldKind.Speeds;
                default: return FeelFieldKind.Unknown;
            }
        }

        /// <summary>
        /// A feel map (`hello.feel`, `config.feel`) made acceptable to this schema's server: a
        /// field it does not list, a value of a kind it cannot take, or a skill it has no speeds
        /// for is left out; a number outside its range is clamped to the nearer end (an int also
        /// rounded); a speed pair with slowest above fastest gets slowest = fastest. Every such
        /// change adds a line to `notes`, in words a designer can act on.
        /// </summary>
        public MsgValue Conform(MsgValue feel, List<string> notes)
        {
            var conformed = MsgValue.Map();
            foreach (var entry in feel.Entries)
            {
                string name = entry.Key.AsString();
                FeelFieldSpec spec = Find(name);
                MsgValue value = spec == null ? null : ConformValue(spec, entry.Value, notes);
                if (spec == null) notes.Add(name + ": the server has no such feel field; not sent");
                else if (value != null) conformed.Add(name, value);
            }
            return conformed.Build();
        }

        static MsgValue ConformValue(FeelFieldSpec spec, MsgValue value, List<string> notes)
        {
            switch (spec.Kind)
            {
                case FeelFieldKind.Float:
                case FeelFieldKind.Int:
                    if (value.Kind != MsgKind.Float && value.Kind != MsgKind.Integer) break;
                    double number = value.AsDouble(), inside = spec.Clamp(number);
                    if (inside != number) notes.Add(spec.Name + ": " + FeelFieldSpec.Number(number) + " is outside " + spec.RangeText() + "; sent " + FeelFieldSpec.Number(inside));
                    else if (spec.Kind == FeelFieldKind.Float) return value;
                    return spec.Kind == FeelFieldKind.Int ? MsgValue.From((long)inside) : MsgValue.From(inside);
                case FeelFieldKind.Str:
                    if (value.Kind != MsgKind.String) break;
                    if (spec.Options.Contains(value.AsString())) return value;
                    notes.Add(spec.Name + ": \"" + value.AsString() + "\" is not " + spec.RangeText() + "; not sent");
                    return null;
                case FeelFieldKind.Speeds:
                    if (value.Kind != MsgKind.Map) break;
                    return ConformSpeeds(spec, value, notes);
            }
            notes.Add(spec.Name + ": this client cannot send a value of type " + spec.TypeName + " here; not sent");
            return null;
        }

        static MsgValue ConformSpeeds(FeelFieldSpec spec, MsgValue speeds, List<string> notes)
        {
            var conformed = MsgValue.Map();
            foreach (var entry in speeds.Entries)
            {
                string skill = entry.Key.AsString();
                if (spec.Default != null && spec.Default.Kind == MsgKind.Map && !spec.Default.TryGet(skill, out _))
                {
                    notes.Add(spec.Name + "." + skill + ": the server has no such skill; not sent");
                    continue;
                }
                IReadOnlyList<MsgValue> pair = entry.Value.Kind == MsgKind.Array ? entry.Value.Items : null;
                if (pair == null || pair.Count != 2)
                {
                    notes.Add(spec.Name + "." + skill + ": not a [slowest, fastest] pair; not sent");
                    continue;
                }
                double slowest = pair[0].AsDouble(), fastest = pair[1].AsDouble();
                double high = spec.Clamp(fastest), low = Math.Min(spec.Clamp(slowest), high);
                if (low != slowest || high != fastest)
                    notes.Add(spec.Name + "." + skill + ": [" + FeelFieldSpec.Number(slowest) + ", " + FeelFieldSpec.Number(fastest) +
                              "] must lie in " + spec.RangeText() + " with slowest <= fastest; sent [" + FeelFieldSpec.Number(low) + ", " + FeelFieldSpec.Number(high) + "]");
                conformed.Add(skill, MsgValue.Array(MsgValue.From(low), MsgValue.From(high)));
            }
            return conformed.Build();
        }
    }
}
