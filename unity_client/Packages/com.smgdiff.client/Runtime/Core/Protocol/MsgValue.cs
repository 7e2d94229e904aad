using System;
using System.Collections.Generic;
using System.Globalization;
using System.Text;

namespace SMGDiff.Core.Protocol
{
    public enum MsgKind { Nil, Boolean, Integer, Float, String, Binary, Array, Map, Extension }

    /// <summary>
    /// One msgpack value, immutable once built. Maps keep their keys in insertion order, because
    /// the canonical encoding (PROTOCOL.md section 3) writes them in a fixed order. Equality is
    /// structural; floats compare by value and integers never equal floats, as in the vectors.
    /// </summary>
    public sealed class MsgValue : IEquatable<MsgValue>
    {
        public static readonly MsgValue Nil = new MsgValue(MsgKind.Nil);
        public static readonly MsgValue True = new MsgValue(MsgKind.Boolean) { integer = 1 };
        public static readonly MsgValue False = new MsgValue(MsgKind.Boolean);

        public MsgKind Kind { get; }

        // One field per storage class; Kind says which is in use. Integers above long.MaxValue
        // (uint64 only) keep their bits in `integer` with `isLargeUnsigned` set.
        long integer;
        bool isLargeUnsigned;
        double number;
        string text;
        byte[] bytes;
        sbyte extensionType;
        List<MsgValue> items;
        List<KeyValuePair<MsgValue, MsgValue>> entries;

        MsgValue(MsgKind kind) { Kind = kind; }

        public static MsgValue From(bool value) { return value ? True : False; }
        public static MsgValue From(long value) { return new MsgValue(MsgKind.Integer) { integer = value }; }

        public static MsgValue FromUInt64(ulong value)
        {
            return new MsgValue(MsgKind.Integer) { integer = unchecked((long)value), isLargeUnsigned = value > long.MaxValue };
        }

        public static MsgValue From(double value) { return new MsgValue(MsgKind.Float) { number = value }; }

        public static MsgValue From(string value)
        {
            if (value == null) throw new ArgumentNullException(nameof(value));
            return new MsgValue(MsgKind.String) { text = value };
        }

        /// <summary>Takes ownership of `value` (no copy).</summary>
        public static MsgValue FromBinary(byte[] value)
        {
            if (value == null) throw new ArgumentNullException(nameof(value));
            return new MsgValue(MsgKind.Binary) { bytes = value };
        }

        public static MsgValue FromExtension(sbyte type, byte[] data)
        {
            if (data == null) throw new ArgumentNullException(nameof(data));
            return new MsgValue(MsgKind.Extension) { extensionType = type, bytes = data };
        }

        public static MsgValue Array(IEnumerable<MsgValue> values)
        {
            return new MsgValue(MsgKind.Array) { items = new List<MsgValue>(values) };
        }

        public static MsgValue Array(params MsgValue[] values) { return Array((IEnumerable<MsgValue>)values); }

        public static MsgValue Strings(IEnumerable<string> values)
        {
            var array = new MsgValue(MsgKind.Array) { items = new List<MsgValue>() };
            foreach (var value in values) array.items.Add(From(value));
            return array;
        }

        public static MsgValue Integers(IEnumerable<int> values)
        {
            var array = new MsgValue(MsgKind.Array) { items = new List<MsgValue>() };
            foreach (var value in values) array.items.Add(From(value));
            return array;
        }

        /// <summary>An empty map to fill with <see cref="MapBuilder"/>.</summary>
        public static MapBuilder Map() { return new MapBuilder(); }

        public static MsgValue Map(IEnumerable<KeyValuePair<MsgValue, MsgValue>> entries)
        {
            return new MsgValue(MsgKind.Map) { entries = new List<KeyValuePair<MsgValue, MsgValue>>(entries) };
        }

        /// <summary>Builds a map in key order; Build() hands out the finished value.</summary>
        public sealed class MapBuilder
        {
            readonly List<KeyValuePair<MsgValue, MsgValue>> entries = new List<KeyValuePair<MsgValue, MsgValue>>();

            public MapBuilder Add(string key, MsgValue value)
            {
                entries.Add(new KeyValuePair<MsgValue, MsgValue>(From(key), value ?? throw new ArgumentNullException(key)));
                return this;
            }

            public MapBuilder Add(string key, string value) { return Add(key, From(value)); }
            public MapBuilder Add(string key, long value) { return Add(key, From(value)); }
            public MapBuilder Add(string key, double value) { return Add(key, From(value)); }
            public MapBuilder Add(string key, bool value) { return Add(key, From(value)); }

            /// <summary>Adds an optional field only when it has a value.</summary>
            public MapBuilder AddIfPresent(string key, MsgValue value) { return value == null ? this : Add(key, value); }
            public MapBuilder AddIfPresent(string key, string value) { return value == null ? this : Add(key, value); }
            public MapBuilder AddIfPresent(string key, long? value) { return value.HasValue ? Add(key, value.Value) : this; }
            public MapBuilder AddIfPresent(string key, bool? value) { return value.HasValue ? Add(key, value.Value) : this; }

            public MsgValue Build() { return Map(entries); }
        }

        public bool IsNil => Kind == MsgKind.Nil;

        public bool AsBool()
        {
            Expect(MsgKind.Boolean);
            return integer != 0;
        }

        public long AsLong()
        {
            Expect(MsgKind.Integer);
            if (isLargeUnsigned) throw new ProtocolException("integer " + AsUInt64() + " is out of the int64 range");
            return integer;
        }

        public ulong AsUInt64()
        {
            Expect(MsgKind.Integer);
            if (integer < 0 && !isLargeUnsigned) throw new ProtocolException("integer " + integer + " is negative");
            return unchecked((ulong)integer);
        }

        /// <summary>Whether this integer needs uint64 (it is above long.MaxValue).</summary>
        public bool IsLargeUnsigned => Kind == MsgKind.Integer && isLargeUnsigned;

        /// <summary>Any msgpack number as a double (the protocol's `float` accepts integers).</summary>
        public double AsDouble()
        {
            if (Kind == MsgKind.Float) return number;
            if (Kind == MsgKind.Integer) return isLargeUnsigned ? (double)unchecked((ulong)integer) : integer;
            throw WrongKind("a number");
        }

        public string AsString()
        {
            Expect(MsgKind.String);
            return text;
        }

        /// <summary>The bytes of a bin or ext value; the caller must not change them.</summary>
        public byte[] AsBytes()
        {
            if (Kind != MsgKind.Binary && Kind != MsgKind.Extension) throw WrongKind("binary");
            return bytes;
        }

        public sbyte ExtensionType
        {
            get { Expect(MsgKind.Extension); return extensionType; }
        }

        public IReadOnlyList<MsgValue> Items
        {
            get { Expect(MsgKind.Array); return items; }
        }

        public IReadOnlyList<KeyValuePair<MsgValue, MsgValue>> Entries
        {
            get { Expect(MsgKind.Map); return entries; }
        }

        /// <summary>Looks up a string key of a map (a linear scan: protocol maps are small).</summary>
        public bool TryGet(string key, out MsgValue value)
        {
            Expect(MsgKind.Map);
            foreach (var entry in entries)
            {
                if (entry.Key.Kind == MsgKind.String && entry.Key.text == key)
                {
                    value = entry.Value;
                    return true;
                }
            }
            value = null;
            return false;
        }

        public MsgValue this[string key]
        {
            get
            {
                if (TryGet(key, out var value)) return value;
                throw new ProtocolException("missing field \"" + key + "\"");
            }
        }

        /// <summary>A copy of this map without the given keys.</summary>
        public MsgValue Without(params string[] keys)
        {
            Expect(MsgKind.Map);
            var kept = new List<KeyValuePair<MsgValue, MsgValue>>();
            foreach (var entry in entries)
            {
                if (entry.Key.Kind != MsgKind.String || System.Array.IndexOf(keys, entry.Key.text) < 0) kept.Add(entry);
            }
            return Map(kept);
        }

        /// <summary>
        /// This map with `changes` laid over it: a key in both whose values are both maps merges
        /// recursively (so `{"speeds": {"dribble": ...}}` changes one skill), any other key in
        /// `changes` replaces or is appended.
        /// </summary>
        public MsgValue MergedWith(MsgValue changes)
        {
            Expect(MsgKind.Map);
            changes.Expect(MsgKind.Map);
            var merged = new List<KeyValuePair<MsgValue, MsgValue>>(entries);
            foreach (var change in changes.entries)
            {
                int index = merged.FindIndex(entry => entry.Key.Equals(change.Key));
                if (index < 0)
                {
                    merged.Add(change);
                    continue;
                }
                var old = merged[index].Value;
                var value = old.Kind == MsgKind.Map && change.Value.Kind == MsgKind.Map ? old.MergedWith(change.Value) : change.Value;
                merged[index] = new KeyValuePair<MsgValue, MsgValue>(change.Key, value);
            }
            return Map(merged);
        }

        void Expect(MsgKind kind)
        {
            if (Kind != kind) throw WrongKind(kind.ToString().ToLowerInvariant());
        }

        ProtocolException WrongKind(string wanted)
        {
            return new ProtocolException("expected " + wanted + ", got " + Kind.ToString().ToLowerInvariant());
        }

        public bool Equals(MsgValue other)
        {
            if (ReferenceEquals(this, other)) return true;
            if (other == null || other.Kind != Kind) return false;
            switch (Kind)
            {
                case MsgKind.Nil: return true;
                case MsgKind.Boolean: return integer == other.integer;
                case MsgKind.Integer: return integer == other.integer && isLargeUnsigned == other.isLargeUnsigned;
                case MsgKind.Float: return number.Equals(other.number);
                case MsgKind.String: return text == other.text;
                case MsgKind.Extension: return extensionType == other.extensionType && BytesEqual(bytes, other.bytes);
                case MsgKind.Binary: return BytesEqual(bytes, other.bytes);
                case MsgKind.Array:
                    if (items.Count != other.items.Count) return false;
                    for (int i = 0; i < items.Count; i++) if (!items[i].Equals(other.items[i])) return false;
                    return true;
                default:
                    if (entries.Count != other.entries.Count) return false;
                    for (int i = 0; i < entries.Count; i++)
                    {
                        if (!entries[i].Key.Equals(other.entries[i].Key) || !entries[i].Value.Equals(other.entries[i].Value)) return false;
                    }
                    return true;
            }
        }

        static bool BytesEqual(byte[] a, byte[] b)
        {
            if (a.Length != b.Length) return false;
            for (int i = 0; i < a.Length; i++) if (a[i] != b[i]) return false;
            return true;
        }

        public override bool Equals(object obj) { return Equals(obj as MsgValue); }

        public override int GetHashCode()
        {
            switch (Kind)
            {
                case MsgKind.Integer: return integer.GetHashCode();
                case MsgKind.Float: return number.GetHashCode();
                case MsgKind.String: return text.GetHashCode();
                case MsgKind.Array: return items.Count * 31 + (int)Kind;
                case MsgKind.Map: return entries.Count * 37 + (int)Kind;
                case MsgKind.Binary:
                case MsgKind.Extension: return bytes.Length * 41 + (int)Kind;
                default: return (int)Kind * 7 + (int)integer;
            }
        }

        /// <summary>A JSON-like rendering for messages in test failures and logs.</summary>
        public override string ToString()
        {
            var builder = new StringBuilder();
            Describe(builder);
            return builder.ToString();
        }

        void Describe(StringBuilder builder)
        {
            switch (Kind)
            {
                case MsgKind.Nil: builder.Append("nil"); break;
                case MsgKind.Boolean: builder.Append(integer != 0 ? "true" : "false"); break;
                case MsgKind.Integer: builder.Append(isLargeUnsigned ? AsUInt64().ToString(CultureInfo.InvariantCulture) : integer.ToString(CultureInfo.InvariantCulture)); break;
                case MsgKind.Float: builder.Append(number.ToString("R", CultureInfo.InvariantCulture)).Append('f'); break;
                case MsgKind.String: builder.Append('"').Append(text).Append('"'); break;
                case MsgKind.Binary: builder.Append("bin[").Append(bytes.Length).Append(']'); break;
                case MsgKind.Extension: builder.Append("ext").Append(extensionType).Append('[').Append(bytes.Length).Append(']'); break;
                case MsgKind.Array:
                    builder.Append('[');
                    for (int i = 0; i < items.Count; i++)
                    {
                        if (i > 0) builder.Append(", ");
                        items[i].Describe(builder);
                    }
                    builder.Append(']');
                    break;
                default:
                    builder.Append('{');
                    for (int i = 0; i < entries.Count; i++)
                    {
                        if (i > 0) builder.Append(", ");
                        entries[i].Key.Describe(builder);
                        builder.Append(": ");
                        entries[i].Value.Describe(builder);
                    }
                    builder.Append('}');
                    break;
            }
        }
    }
}
