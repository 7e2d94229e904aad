using System;
using System.Collections.Generic;
using System.Globalization;
using System.Text;

namespace SMGDiff.Core.Protocol
{
    /// <summary>
    /// JSON text to and from <see cref="MsgValue"/>, for the recording format (PROTOCOL.md
    /// section 8) and the test vectors. As the vectors define it, a number written with a '.' or
    /// an exponent is a float, one without is an integer; objects keep their key order.
    /// </summary>
    public static class Json
    {
        public static MsgValue Parse(string text)
        {
            return new Parser(text).ParseDocument();
        }

        /// <summary>One line of JSON (no newlines inside), with ", " and ": " separators.</summary>
        public static string Write(MsgValue value)
        {
            var builder = new StringBuilder();
            Write(value, builder);
            return builder.ToString();
        }

        public static void Write(MsgValue value, StringBuilder builder)
        {
            switch (value.Kind)
            {
                case MsgKind.Nil: builder.Append("null"); break;
                case MsgKind.Boolean: builder.Append(value.AsBool() ? "true" : "false"); break;
                case MsgKind.Integer:
                    builder.Append(value.IsLargeUnsigned
                        ? value.AsUInt64().ToString(CultureInfo.InvariantCulture)
                        : value.AsLong().ToString(CultureInfo.InvariantCulture));
                    break;
                case MsgKind.Float: builder.Append(FormatFloat(value.AsDouble())); break;
                case MsgKind.String: WriteString(value.AsString(), builder); break;
                case MsgKind.Array:
                    builder.Append('[');
                    for (int i = 0; i < value.Items.Count; i++)
                    {
                        if (i > 0) builder.Append(", ");
                        Write(value.Items[i], builder);
                    }
                    builder.Append(']');
                    break;
                case MsgKind.Map:
                    builder.Append('{');
                    for (int i = 0; i < value.Entries.Count; i++)
                    {
                        var entry = value.Entries[i];
                        if (entry.Key.Kind != MsgKind.String) throw new ArgumentException("JSON object keys must be strings, got " + entry.Key);
                        if (i > 0) builder.Append(", ");
                        WriteString(entry.Key.AsString(), builder);
                        builder.Append(": ");
                        Write(entry.Value, builder);
                    }
                    builder.Append('}');
                    break;
                default:
                    throw new ArgumentException("JSON has no " + value.Kind.ToString().ToLowerInvariant() + " values");
            }
        }

        /// <summary>The shortest text that reads back as the same double, always with a '.' or an exponent.</summary>
        static string FormatFloat(double value)
        {
            if (double.IsNaN(value) || double.IsInfinity(value)) throw new ArgumentException("JSON has no NaN or infinity (got " + value + ")");
            var text = value.ToString("R", CultureInfo.InvariantCulture);
            // "R" does not round-trip every double on every runtime; G17 always does.
            if (double.Parse(text, CultureInfo.InvariantCulture) != value) text = value.ToString("G17", CultureInfo.InvariantCulture);
            return text.IndexOfAny(new[] { '.', 'E', 'e' }) < 0 ? text + ".0" : text;
        }

        static void WriteString(string text, StringBuilder builder)
        {
            builder.Append('"');
            foreach (var c in text)
            {
                switch (c)
                {
                    case '"': builder.Append("\\\""); break;
                    case '\\': builder.Append("\\\\"); break;
                    case '\n': builder.Append("\\n"); break;
                    case '\r': builder.Append("\\r"); break;
                    case '\t': builder.Append("\\t"); break;
                    default:
                        if (c < 0x20) builder.Append("\\u").Append(((int)c).ToString("x4", CultureInfo.InvariantCulture));
                        else builder.Append(c);
                        break;
                }
            }
            builder.Append('"');
        }

        sealed class Parser
        {
            const int MaxDepth = 64;
            readonly string text;
            int position;

            public Parser(string text) { this.text = text ?? throw new ArgumentNullException(nameof(text)); }

            public MsgValue ParseDocument()
            {
                var value = ParseValue(0);
                SkipWhitespace();
                if (position != text.Length) throw Fail("text after the JSON value");
                return value;
            }

            MsgValue ParseValue(int depth)
            {
                if (depth > MaxDepth) throw Fail("nested deeper than " + MaxDepth);
                SkipWhitespace();
                if (position >= text.Length) throw Fail("unexpected end");
                char c = text[position];
                switch (c)
                {
                    case '{': return ParseObject(depth);
                    case '[': return ParseArray(depth);
                    case '"': return MsgValue.From(ParseString());
                    case 't': return Literal("true", MsgValue.True);
                    case 'f': return Literal("false", MsgValue.False);
                    case 'n': return Literal("null", MsgValue.Nil);
                    default:
                        if (c == '-' || (c >= '0' && c <= '9')) return ParseNumber();
                        throw Fail("unexpected '" + c + "'");
                }
            }

            MsgValue ParseObject(int depth)
            {
                position++;
                var entries = new List<KeyValuePair<MsgValue, MsgValue>>();
                SkipWhitespace();
                if (TryConsume('}')) return MsgValue.Map(entries);
                while (true)
                {
                    SkipWhitespace();
                    if (position >= text.Length || text[position] != '"') throw Fail("expected a string key");
                    var key = MsgValue.From(ParseString());
                    SkipWhitespace();
                    Expect(':');
                    entries.Add(new KeyValuePair<MsgValue, MsgValue>(key, ParseValue(depth + 1)));
                    SkipWhitespace();
                    if (TryConsume('}')) return MsgValue.Map(entries);
                    Expect(',');
                }
            }

            MsgValue ParseArray(int depth)
            {
                position++;
                var items = new List<MsgValue>();
                SkipWhitespace();
                if (TryConsume(']')) return MsgValue.Array(items);
                while (true)
                {
                    items.Add(ParseValue(depth + 1));
                    SkipWhitespace();
                    if (TryConsume(']')) return MsgValue.Array(items);
                    Expect(',');
                }
            }

            string ParseString()
            {
                position++;
                var builder = new StringBuilder();
                while (true)
                {
                    if (position >= text.Length) throw Fail("unterminated string");
                    char c = text[position++];
                    if (c == '"') return builder.ToString();
                    if (c < 0x20) throw Fail("control character in a string");
                    if (c != '\\')
                    {
                        builder.Append(c);
                        continue;
                    }
                    if (position >= text.Length) throw Fail("unterminated escape");
                    char escaped = text[position++];
                    switch (escaped)
                    {
                        case '"': builder.Append('"'); break;
                        case '\\': builder.Append('\\'); break;
                        case '/': builder.Append('/'); break;
                        case 'b': builder.Append('\b'); break;
                        case 'f': builder.Append('\f'); break;
                        case 'n': builder.Append('\n'); break;
                        case 'r': builder.Append('\r'); break;
                        case 't': builder.Append('\t'); break;
                        case 'u':
                            if (position + 4 > text.Length ||
                                !int.TryParse(text.Substring(position, 4), NumberStyles.AllowHexSpecifier, CultureInfo.InvariantCulture, out var code))
                            {
                                throw Fail("bad \\u escape");
                            }
                            builder.Append((char)code);
                            position += 4;
                            break;
                        default: throw Fail("bad escape \\" + escaped);
                    }
                }
            }

            MsgValue ParseNumber()
            {
                int start = position;
                bool isFloat = false;
                if (text[position] == '-') position++;
                while (position < text.Length)
                {
                    char c = text[position];
                    if (c == '.' || c == 'e' || c == 'E') isFloat = true;
                    else if (!(c >= '0' && c <= '9') && c != '+' && c != '-') break;
                    position++;
                }
                var number = text.Substring(start, position - start);
                if (isFloat)
                {
                    if (double.TryParse(number, NumberStyles.Float, CultureInfo.InvariantCulture, out var real)) return MsgValue.From(real);
                }
                else
                {
                    if (long.TryParse(number, NumberStyles.AllowLeadingSign, CultureInfo.InvariantCulture, out var integer)) return MsgValue.From(integer);
                    if (ulong.TryParse(number, NumberStyles.None, CultureInfo.InvariantCulture, out var large)) return MsgValue.FromUInt64(large);
                }
                throw Fail("bad number \"" + number + "\"");
            }

            MsgValue Literal(string word, MsgValue value)
            {
                if (string.CompareOrdinal(text, position, word, 0, word.Length) != 0) throw Fail("unexpected word");
                position += word.Length;
                return value;
            }

            void SkipWhitespace()
            {
                while (position < text.Length && (text[position] == ' ' || text[position] == '\t' || text[position] == '\n' || text[position] == '\r')) position++;
            }

            bool TryConsume(char c)
            {
                if (position < text.Length && text[position] == c)
                {
                    position++;
                    return true;
                }
                return false;
            }

            void Expect(char c)
            {
                if (!TryConsume(c)) throw Fail("expected '" + c + "'");
            }

            FormatException Fail(string problem)
            {
                return new FormatException("JSON: " + problem + " at character " + position);
            }
        }
    }
}
