using System;
using System.Collections.Generic;

namespace SMGDiff.Core.Protocol
{
    /// <summary>
    /// A typed protocol message (PROTOCOL.md section 6). ToValue writes the fields in the order
    /// the page lists them, so <c>MessageCodec.Encode</c> gives the canonical bytes.
    /// </summary>
    public abstract class Message
    {
        public abstract string Type { get; }
        public abstract MsgValue ToValue();

        /// <summary>A map that starts with this message's "type".</summary>
        protected MsgValue.MapBuilder Fields() { return MsgValue.Map().Add("type", Type); }

        public override string ToString() { return ToValue().ToString(); }
    }

    /// <summary>
    /// A message of a type this client does not know: a newer minor version may add types, and a
    /// receiver ignores them (PROTOCOL.md section 1).
    /// </summary>
    public sealed class UnknownMessage : Message
    {
        readonly string type;
        public MsgValue Value { get; }

        public UnknownMessage(string type, MsgValue value)
        {
            this.type = type;
            Value = value;
        }

        public override string Type => type;
        public override MsgValue ToValue() { return Value; }
    }

    /// <summary>Reads a message's fields with errors that name the message and the field.</summary>
    public sealed class MessageFields
    {
        readonly MsgValue map;
        readonly string type;

        public MessageFields(MsgValue map, string type)
        {
            this.map = map;
            this.type = type;
        }

        /// <summary>A required field.</summary>
        public MsgValue Get(string key)
        {
            if (!map.TryGet(key, out var value)) throw new ProtocolException(type + ": missing field \"" + key + "\"");
            return value;
        }

        /// <summary>An optional field; nil counts as left out. Null when absent.</summary>
        public MsgValue Optional(string key)
        {
            return map.TryGet(key, out var value) && !value.IsNil ? value : null;
        }

        public string String(string key) { return Read(key, value => value.AsString()); }
        public long Long(string key) { return Read(key, value => value.AsLong()); }
        public int Int(string key) { return Read(key, value => checked((int)value.AsLong())); }
        public double Double(string key) { return Read(key, value => value.AsDouble()); }
        public bool Bool(string key) { return Read(key, value => value.AsBool()); }

        public MsgValue Map(string key)
        {
            return Read(key, value =>
            {
                if (value.Kind != MsgKind.Map) throw new ProtocolException("expected map, got " + value.Kind.ToString().ToLowerInvariant());
                return value;
            });
        }

        public FloatArray Floats(string key) { return Read(key, value => FloatArray.FromValue(value, key)); }

        public string[] Strings(string key)
        {
            return Read(key, value => ConvertItems(value.Items, item => item.AsString()));
        }

        public int[] Ints(string key)
        {
            return Read(key, value => ConvertItems(value.Items, item => checked((int)item.AsLong())));
        }

        public string OptionalString(string key)
        {
            var value = Optional(key);
            return value == null ? null : Read(key, found => found.AsString());
        }

        public long? OptionalLong(string key)
        {
            var value = Optional(key);
            return value == null ? (long?)null : Read(key, found => found.AsLong());
        }

        public bool? OptionalBool(string key)
        {
            var value = Optional(key);
            return value == null ? (bool?)null : Read(key, found => found.AsBool());
        }

        /// <summary>An optional array of integers; null when absent.</summary>
        public int[] OptionalInts(string key)
        {
            return Optional(key) == null ? null : Ints(key);
        }

        public MsgValue OptionalMap(string key)
        {
            return Optional(key) == null ? null : Map(key);
        }

        T Read<T>(string key, Func<MsgValue, T> convert)
        {
            var value = Get(key);
            try
            {
                return convert(value);
            }
            catch (ProtocolException error)
            {
                throw new ProtocolException(type + "." + key + ": " + error.Message, error);
            }
            catch (OverflowException error)
            {
                throw new ProtocolException(type + "." + key + ": value out of range", error);
            }
        }

        static T[] ConvertItems<T>(IReadOnlyList<MsgValue> items, Func<MsgValue, T> convert)
        {
            var result = new T[items.Count];
            for (int i = 0; i < result.Length; i++) result[i] = convert(items[i]);
            return result;
        }
    }
}
