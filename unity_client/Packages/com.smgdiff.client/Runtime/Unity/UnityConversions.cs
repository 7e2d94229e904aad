using SMGDiff.Core.Geometry;
using UnityEngine;

namespace SMGDiff.Unity
{
    /// <summary>
    /// Core values as Unity's types. Core has already converted them to Unity's left-handed frame
    /// (Handedness), so these only copy components.
    /// </summary>
    public static class UnityConversions
    {
        public static Vector3 ToVector3(this Vec3 v) => new Vector3(v.X, v.Y, v.Z);

        public static Quaternion ToQuaternion(this Quat q) => new Quaternion(q.X, q.Y, q.Z, q.W);
    }
}
