using System;
using System.Text;

namespace SMGDiff.Core.Protocol
{
    /// <summary>
    /// Writes msgpack in the canonical form of PROTOCOL.md section 3, so encoded messages compare
    /// byte for byte with the vectors: the shortest integer form, every non-integer as float64,
    /// the shortest string, binary, array and map headers, map keys in the order given.
    /// </summary>
    public sealed class MsgPackWriter
    {
        static readonly UTF8Encoding Utf8 = new UTF8Encoding(false, true);

        byte[] buffer;
        int length;

        public MsgPackWriter(int capacity = 256) { buffer = new byte[Math.Max(16, capacity)]; }

        public int Length => length;

        public byte[] ToArray()
        {
            var result = new byte[length];
            Buffer.BlockCopy(buffer, 0, result, 0, length);
            return result;
        }

        public static byte[] Encode(MsgValue value)
        {
            var writer = new MsgPackWriter();
            writer.Write(value);
            return writer.ToArray();
        }

        public void Write(MsgValue value)
        {
            switch (value.Kind)
            {
                case MsgKind.Nil: WriteNil(); break;
                case MsgKind.Boolean: WriteBool(value.AsBool()); break;
                case MsgKind.Integer:
                    if (value.IsLargeUnsigned) WriteUInt64(value.AsUInt64());
                    else WriteInteger(value.AsLong());
                    break;
                case MsgKind.Float: WriteFloat64(value.AsDouble()); break;
                case MsgKind.String: WriteString(value.AsString()); break;
                case MsgKind.Binary: WriteBinary(value.AsBytes(), 0, value.AsBytes().Length); break;
                case MsgKind.Extension: WriteExtension(value.ExtensionType, value.AsBytes()); break;
                case MsgKind.Array:
                    WriteArrayHeader(value.Items.Count);
                    foreach (var item in value.Items) Write(item);
                    break;
                default:
                    WriteMapHeader(value.Entries.Count);
                    foreach (var entry in value.Entries)
                    {
                        Write(entry.Key);
                        Write(entry.Value);
                    }
                    break;
            }
        }

        public void WriteNil() { WriteByte(0xc0); }
        public void WriteBool(bool value) { WriteByte(value ? (byte)0xc3 : (byte)0xc2); }

        public void WriteInteger(long value)
        {
            if (value >= 0)
            {
                WriteUInt64((ulong)value);
                return;
            }
            ulong bits = unchecked((ulong)value);
            if (value >= -32) WriteByte((byte)bits);
            else if (value >= sbyte.MinValue) WriteHeader(0xd0, bits, 1);
            else if (value >= short.MinValue) WriteHeader(0xd1, bits, 2);
            else if (value >= int.MinValue) WriteHeader(0xd2, bits, 4);
            else WriteHeader(0xd3, bits, 8);
        }

        public void WriteUInt64(ulong value)
        {
            if (value <= 0x7f) WriteByte((byte)value);
            else if (value <= byte.MaxValue) WriteHeader(0xcc, value, 1);
            else if (value <= ushort.MaxValue) WriteHeader(0xcd, value, 2);
            else if (value <= uint.MaxValue) WriteHeader(0xce, value, 4);
            else WriteHeader(0xcf, value, 8);
        }

        public void WriteFloat64(double value)
        {
            WriteHeader(0xcb, unchecked((ulong)BitConverter.DoubleToInt64Bits(value)), 8);
        }

        public void WriteString(string value)
        {
            int count = Utf8.GetByteCount(value);
            if (count < 32) WriteByte((byte)(0xa0 | count));
            else WriteSized(0xd9, count);
            Reserve(count);
            length += Utf8.GetBytes(value, 0, value.Length, buffer, length);
        }

        public void WriteBinary(byte[] data, int offset, int count)
        {
            WriteSized(0xc4, count);
            WriteRaw(data, offset, count);
        }

        public void WriteExtension(sbyte type, byte[] data)
        {
            switch (data.Length)
            {
                case 1: WriteByte(0xd4); break;
                case 2: WriteByte(0xd5); break;
                case 4: WriteByte(0xd6); break;
                case 8: WriteByte(0xd7); break;
                case 16: WriteByte(0xd8); break;
                default: WriteSized(0xc7, data.Length); break;
            }
            WriteByte(unchecked((byte)type));
            WriteRaw(data, 0, data.Length);
        }

        public void WriteArrayHeader(int count)
        {
            if (count < 16) WriteByte((byte)(0x90 | count));
            else WriteWide(0xdc, count);
        }

        public void WriteMapHeader(int count)
        {
            if (count < 16) WriteByte((byte)(0x80 | count));
            else WriteWide(0xde, count);
        }

        /// <summary>The 8/16/32-bit length forms of str, bin and ext, whose first codes are consecutive.</summary>
        void WriteSized(byte code8, int count)
        {
            if (count <= byte.MaxValue) WriteHeader(code8, (ulong)count, 1);
            else if (count <= ushort.MaxValue) WriteHeader((byte)(code8 + 1), (ulong)count, 2);
            else WriteHeader((byte)(code8 + 2), (ulong)count, 4);
        }

        /// <summary>The 16/32-bit length forms of array and map.</summary>
        void WriteWide(byte code16, int count)
        {
            if (count <= ushort.MaxValue) WriteHeader(code16, (ulong)count, 2);
            else WriteHeader((byte)(code16 + 1), (ulong)count, 4);
        }

        /// <summary>A code byte and then the low `size` bytes of `value`, big-endian as msgpack wants.</summary>
        void WriteHeader(byte code, ulong value, int size)
        {
            Reserve(1 + size);
            buffer[length++] = code;
            for (int shift = (size - 1) * 8; shift >= 0; shift -= 8) buffer[length++] = (byte)(value >> shift);
        }

        void WriteByte(byte value)
        {
            Reserve(1);
            buffer[length++] = value;
        }

        void WriteRaw(byte[] data, int offset, int count)
        {
            Reserve(count);
            Buffer.BlockCopy(data, offset, buffer, length, count);
            length += count;
        }

        void Reserve(int extra)
        {
            if (length + extra <= buffer.Length) return;
            var grown = new byte[Math.Max(buffer.Length * 2, length + extra)];
            Buffer.BlockCopy(buffer, 0, grown, 0, length);
            buffer = grown;
        }
    }
}
