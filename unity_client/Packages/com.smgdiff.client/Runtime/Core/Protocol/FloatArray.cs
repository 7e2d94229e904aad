using System;

namespace SMGDiff.Core.Protocol
{
    /// <summary>
    /// A float32 array with a shape, row-major (last index fastest): on the wire the map
    /// {"shape": [d0, d1, ...], "data": bin of little-endian float32} (PROTOCOL.md section 3).
    /// </summary>
    public sealed class FloatArray
    {
        public int[] Shape { get; }
        public float[] Data { get; }

        public FloatArray(int[] shape, float[] data)
        {
            Shape = shape ?? throw new ArgumentNullException(nameof(shape));
            Data = data ?? throw new ArgumentNullException(nameof(data));
            long size = ValueCount(shape);
            if (size != data.Length) throw new ArgumentException("shape " + ShapeText(shape) + " holds " + size + " values, data has " + data.Length);
        }

        public static FloatArray Zeros(params int[] shape)
        {
            long size = ValueCount(shape);
            if (size < 0) throw new ArgumentException("shape " + ShapeText(shape) + " is not a valid float array shape");
            return new FloatArray(shape, new float[size]);
        }

        /// <summary>d0 * d1 * ..., or -1 for a negative dimension or more than int.MaxValue values.</summary>
        static long ValueCount(int[] shape)
        {
            long size = 1;
            foreach (var dimension in shape)
            {
                if (dimension < 0) return -1;
                size *= dimension;
                if (size > int.MaxValue) return -1;
            }
            return size;
        }

        public int Rank => Shape.Length;

        public float this[int i] => Data[i];
        public float this[int i, int j] => Data[i * Shape[1] + j];
        public float this[int i, int j, int k] => Data[(i * Shape[1] + j) * Shape[2] + k];

        /// <summary>Whether the shape is exactly `expected`.</summary>
        public bool HasShape(params int[] expected)
        {
            if (expected.Length != Shape.Length) return false;
            for (int i = 0; i < expected.Length; i++) if (expected[i] != Shape[i]) return false;
            return true;
        }

        public string ShapeText() { return ShapeText(Shape); }

        static string ShapeText(int[] shape) { return "[" + string.Join(", ", shape) + "]"; }

        public MsgValue ToValue()
        {
            var bytes = new byte[Data.Length * sizeof(float)];
            Buffer.BlockCopy(Data, 0, bytes, 0, bytes.Length);
            if (!BitConverter.IsLittleEndian) SwapEvery4(bytes);
            return MsgValue.Map().Add("shape", MsgValue.Integers(Shape)).Add("data", MsgValue.FromBinary(bytes)).Build();
        }

        public static FloatArray FromValue(MsgValue value, string field)
        {
            try
            {
                var shapeItems = value["shape"].Items;
                var shape = new int[shapeItems.Count];
                for (int i = 0; i < shape.Length; i++)
                {
                    long dimension = shapeItems[i].AsLong();
                    if (dimension < 0 || dimension > int.MaxValue) throw new ProtocolException("dimension " + dimension + " is out of range");
                    shape[i] = (int)dimension;
                }
                var bytes = value["data"].AsBytes();
                long size = ValueCount(shape);
                if (size < 0 || bytes.Length != size * sizeof(float))
                {
                    throw new ProtocolException("shape " + ShapeText(shape) + " needs " + size * sizeof(float) + " bytes of data, has " + bytes.Length);
                }
                var data = new float[size];
                if (BitConverter.IsLittleEndian)
                {
                    Buffer.BlockCopy(bytes, 0, data, 0, bytes.Length);
                }
                else
                {
                    var swapped = (byte[])bytes.Clone();
                    SwapEvery4(swapped);
                    Buffer.BlockCopy(swapped, 0, data, 0, swapped.Length);
                }
                return new FloatArray(shape, data);
            }
            catch (ProtocolException error)
            {
                throw new ProtocolException("float array \"" + field + "\": " + error.Message, error);
            }
        }

        static void SwapEvery4(byte[] bytes)
        {
            for (int i = 0; i + 3 < bytes.Length; i += 4)
            {
                Array.Reverse(bytes, i, 4);
            }
        }
    }
}
