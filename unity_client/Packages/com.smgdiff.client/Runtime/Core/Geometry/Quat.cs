using System;

namespace SMGDiff.Core.Geometry
{
    /// <summary>
    /// A rotation quaternion (w, x, y, z), the component order of the protocol. Products compose
    /// right to left: (a * b) rotates by b first, then by a, as Unity's Quaternion does.
    /// </summary>
    [Serializable]
    public struct Quat : IEquatable<Quat>
    {
        public float W;
        public float X;
        public float Y;
        public float Z;

        public Quat(float w, float x, float y, float z)
        {
            W = w;
            X = x;
            Y = y;
            Z = z;
        }

        public static readonly Quat Identity = new Quat(1f, 0f, 0f, 0f);

        public Quat Conjugate => new Quat(W, -X, -Y, -Z);

        public Quat Normalized
        {
            get
            {
                float length = (float)Math.Sqrt(W * W + X * X + Y * Y + Z * Z);
                return length > 1e-12f ? new Quat(W / length, X / length, Y / length, Z / length) : Identity;
            }
        }

        public static Quat operator *(Quat a, Quat b) => new Quat(
            a.W * b.W - a.X * b.X - a.Y * b.Y - a.Z * b.Z,
            a.W * b.X + a.X * b.W + a.Y * b.Z - a.Z * b.Y,
            a.W * b.Y - a.X * b.Z + a.Y * b.W + a.Z * b.X,
            a.W * b.Z + a.X * b.Y - a.Y * b.X + a.Z * b.W);

        public static Vec3 operator *(Quat q, Vec3 v)
        {
            // v' = v + 2w (u x v) + 2 u x (u x v), u the vector part: no trigonometry, no allocation.
            var u = new Vec3(q.X, q.Y, q.Z);
            Vec3 uv = Vec3.Cross(u, v);
            Vec3 uuv = Vec3.Cross(u, uv);
            return v + uv * (2f * q.W) + uuv * 2f;
        }

        public static float Dot(Quat a, Quat b) => a.W * b.W + a.X * b.X + a.Y * b.Y + a.Z * b.Z;

        public static Quat AxisAngle(Vec3 axis, float radians)
        {
            float length = axis.Length;
            if (length < 1e-12f) return Identity;
            float s = (float)Math.Sin(radians * 0.5) / length;
            return new Quat((float)Math.Cos(radians * 0.5), axis.X * s, axis.Y * s, axis.Z * s);
        }

        /// <summary>The rotation as one vector: axis times angle in radians (the log map, doubled).</summary>
        public Vec3 ToScaledAxis()
        {
            // The short way round: q and -q are the same rotation.
            Quat q = W < 0f ? new Quat(-W, -X, -Y, -Z) : this;
            double sinHalf = Math.Sqrt(q.X * q.X + q.Y * q.Y + q.Z * q.Z);
            if (sinHalf < 1e-9) return new Vec3(2f * q.X, 2f * q.Y, 2f * q.Z);
            double angle = 2.0 * Math.Atan2(sinHalf, q.W);
            float scale = (float)(angle / sinHalf);
            return new Vec3(q.X * scale, q.Y * scale, q.Z * scale);
        }

        public static Quat FromScaledAxis(Vec3 scaledAxis) => AxisAngle(scaledAxis, scaledAxis.Length);

        /// <summary>Spherical interpolation along the shorter arc; t = 0 gives a, t = 1 gives b.</summary>
        public static Quat Slerp(Quat a, Quat b, float t)
        {
            float cos = Dot(a, b);
            if (cos < 0f)
            {
                b = new Quat(-b.W, -b.X, -b.Y, -b.Z);
                cos = -cos;
            }
            float wa, wb;
            if (cos > 0.9995f)
            {
                // Nearly parallel: sin(angle) would divide by almost zero; a normalized lerp is exact enough.
                wa = 1f - t;
                wb = t;
            }
            else
            {
                double angle = Math.Acos(cos);
                double sin = Math.Sin(angle);
                wa = (float)(Math.Sin((1.0 - t) * angle) / sin);
                wb = (float)(Math.Sin(t * angle) / sin);
            }
            return new Quat(wa * a.W + wb * b.W, wa * a.X + wb * b.X, wa * a.Y + wb * b.Y, wa * a.Z + wb * b.Z).Normalized;
        }

        /// <summary>Angle in radians between two rotations (0 .. pi).</summary>
        public static float Angle(Quat a, Quat b)
        {
            double cos = Math.Min(1.0, Math.Abs(Dot(a.Normalized, b.Normalized)));
            return (float)(2.0 * Math.Acos(cos));
        }

        public bool Equals(Quat other) => W == other.W && X == other.X && Y == other.Y && Z == other.Z;
        public override bool Equals(object obj) => obj is Quat other && Equals(other);
        public override int GetHashCode() =>
            ((W.GetHashCode() * 397 ^ X.GetHashCode()) * 397 ^ Y.GetHashCode()) * 397 ^ Z.GetHashCode();
        public override string ToString() => $"(w {W:R}, x {X:R}, y {Y:R}, z {Z:R})";
    }
}
