using System;
using System.Collections.Generic;
using System.Text;

namespace SMGDiff.Core.Protocol
{
    /// <summary>
    /// Reads any valid msgpack into <see cref="MsgValue"/>, not only the canonical form. Bytes
    /// from the network are untrusted: every length is checked against the bytes left before
    /// anything is allocated, and nesting is limited, so bad input fails with a
    /// <see cref="ProtocolException"/> and never with an out-of-memory or a stack overflow.
    /// </summary>
    public sealed class MsgPackReader
    {
        public const int MaxDepth = 64;

        static readonly UTF8Encoding Utf8 = new UTF8Encoding(false, true);

        readonly byte[] data;
        readonly int end;
        int position;

        MsgPackReader(byte[] data, int offset, int count)
        {
            if (data == null) throw new ArgumentNullException(nameof(data));
            if (offset < 0 || count < 0 || offset + count > data.Length) throw new ArgumentOutOfRangeException(nameof(count));
            this.data = data;
            position = offset;
            end = offset + count;
        }

        /// <summary>Decodes exactly one value that fills the whole slice.</summary>
        public static MsgValue Decode(byte[] data, int offset, int count)
        {
            var reader = new MsgPackReader(data, offset, count);
            var value = reader.ReadValue(0);
            if (reader.position != reader.end)
            {
                throw new ProtocolException((reader.end - reader.position) + " bytes left after one msgpack value");
            }
            return value;
        }

        public static MsgValue Decode(byte[] data) { return Decode(data, 0, data.Length); }

        MsgValue ReadValue(int depth)
        {
            if (depth > MaxDepth) throw new ProtocolException("msgpack nested deeper than " + MaxDepth);
            byte code = ReadByte();
            if (code <= 0x7f) return MsgValue.From((long)code);
            if (code >= 0xe0) return MsgValue.From((long)unchecked((sbyte)code));
            if (code <= 0x8f) return ReadMap(code & 0x0f, depth);
            if (code <= 0x9f) return ReadArray(code & 0x0f, depth);
            if (code <= 0xbf) return ReadString(code & 0x1f);
            switch (code)
            {
                case 0xc0: return MsgValue.Nil;
                case 0xc2: return MsgValue.False;
                case 0xc3: return MsgValue.True;
                case 0xc4: return MsgValue.FromBinary(ReadBytes(ReadLength(1)));
                case 0xc5: return MsgValue.FromBinary(ReadBytes(ReadLength(2)));
                case 0xc6: return MsgValue.FromBinary(ReadBytes(ReadLength(4)));
                case 0xc7: return ReadExtension(ReadLength(1));
                case 0xc8: return ReadExtension(ReadLength(2));
                case 0xc9: return ReadExtension(ReadLength(4));
                case 0xca: return MsgValue.From((double)SingleFromBits((uint)ReadBigEndian(4)));
                case 0xcb: return MsgValue.From(BitConverter.Int64BitsToDouble(unchecked((long)ReadBigEndian(8))));
                case 0xcc: return MsgValue.From((long)ReadBigEndian(1));
                case 0xcd: return MsgValue.From((long)ReadBigEndian(2));
                case 0xce: return MsgValue.From((long)ReadBigEndian(4));
                case 0xcf: return MsgValue.FromUInt64(ReadBigEndian(8));
                case 0xd0: return MsgValue.From((long)unchecked((sbyte)ReadBigEndian(1)));
                case 0xd1: return MsgValue.From((long)unchecked((short)ReadBigEndian(2)));
                case 0xd2: return MsgValue.From((long)unchecked((int)ReadBigEndian(4)));
                case 0xd3: return MsgValue.From(unchecked((long)ReadBigEndian(8)));
                case 0xd4: return ReadExtension(1);
                case 0xd5: return ReadExtension(2);
                case 0xd6: return ReadExtension(4);
                case 0xd7: return ReadExtension(8);
                case 0xd8: return ReadExtension(16);
                case 0xd9: return ReadString(ReadLength(1));
                case 0xda: return ReadString(ReadLength(2));
                case 0xdb: return ReadString(ReadLength(4));
                case 0xdc: return ReadArray(ReadLength(2), depth);
                case 0xdd: return ReadArray(ReadLength(4), depth);
                case 0xde: return ReadMap(ReadLength(2), depth);
                case 0xdf: return ReadMap(ReadLength(4), depth);
                default: throw new ProtocolException("0xc1 is not a msgpack type code (at byte " + (position - 1) + ")");
            }
        }

        MsgValue ReadArray(int count, int depth)
        {
            // Every element takes at least one byte: a count beyond the bytes left is a lie.
            RequireBytes(count);
            var items = new List<MsgValue>(count);
            for (int i = 0; i < count; i++) items.Add(ReadValue(depth + 1));
            return MsgValue.Array(items);
        }

        MsgValue ReadMap(int count, int depth)
        {
            RequireBytes(2L * count);
            var entries = new List<KeyValuePair<MsgValue, MsgValue>>(count);
            for (int i = 0; i < count; i++)
            {
                var key = ReadValue(depth + 1);
                entries.Add(new KeyValuePair<MsgValue, MsgValue>(key, ReadValue(depth + 1)));
            }
            return MsgValue.Map(entries);
        }

        MsgValue ReadString(int count)
        {
            RequireBytes(count);
            try
            {
                var text = Utf8.GetString(data, position, count);
                position += count;
                return MsgValue.From(text);
            }
            catch (ArgumentException error)
            {
                throw new ProtocolException("a msgpack string is not valid UTF-8", error);
            }
        }

        MsgValue ReadExtension(int count)
        {
            var type = unchecked((sbyte)ReadByte());
            return MsgValue.FromExtension(type, ReadBytes(count));
        }

        int ReadLength(int size)
        {
            ulong length = ReadBigEndian(size);
            if (length > int.MaxValue) throw new ProtocolException("msgpack length " + length + " is too large");
            return (int)length;
        }

        ulong ReadBigEndian(int size)
        {
            RequireBytes(size);
            ulong value = 0;
            for (int i = 0; i < size; i++) value = (value << 8) | data[position++];
            return value;
        }

        byte[] ReadBytes(int count)
        {
            RequireBytes(count);
            var bytes = new byte[count];
            Buffer.BlockCopy(data, position, bytes, 0, count);
            position += count;
            return bytes;
        }

        byte ReadByte()
        {
            RequireBytes(1);
            return data[position++];
        }

        void RequireBytes(long count)
        {
            if (count > end - position)
            {
                throw new ProtocolException("msgpack truncated: needs " + count + " more bytes at byte " + position + ", has " + (end - position));
            }
        }

        static float SingleFromBits(uint bits)
        {
            // Both calls use the machine's byte order, so they cancel out on any machine.
            return BitConverter.ToSingle(BitConverter.GetBytes(bits), 0);
        }
    }
}
