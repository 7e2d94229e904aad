namespace SMGDiff.Core.Geometry
{
    /// <summary>
    /// The one conversion between the server's right-handed frame (Y up, forward +Z, the
    /// character's left +X) and Unity's left-handed one (Y up, forward +Z, right +X). Both frames
    /// share Y and Z, so the change is the mirror x -> -x. A rotation's axis is a pseudovector and
    /// mirrors with a sign flip (-Mirror(axis)), which is why a quaternion keeps w and x and
    /// negates y and z. The mirror is its own inverse: the same functions convert both ways.
    /// </summary>
    public static class Handedness
    {
        public static Vec3 MirrorPosition(Vec3 position) => new Vec3(-position.X, position.Y, position.Z);

        public static Quat MirrorRotation(Quat rotation) => new Quat(rotation.W, rotation.X, -rotation.Y, -rotation.Z);

        /// <summary>A heading about +Y (radians, 0 facing +Z) in the other frame.</summary>
        public static float MirrorHeading(float heading) => -heading;

        /// <summary>A direction on the ground, (x, z), in the other frame.</summary>
        public static Vec2 MirrorGroundDirection(Vec2 xz) => new Vec2(-xz.X, xz.Y);
    }
}
