using SMGDiff.Core.Geometry;

namespace SMGDiff.Core.Control
{
    /// <summary>The fields of one `control` message (PROTOCOL.md section 6), in the server's frame.</summary>
    public struct ControlInput
    {
        /// <summary>Wished direction (x, z) on the server's ground, unit length or zero.</summary>
        public Vec2 Direction;

        /// <summary>Press intensity 0 .. 1; 0 means no movement.</summary>
        public float Intensity;

        /// <summary>One of the skills the server offered in `welcome`.</summary>
        public string Skill;

        /// <summary>True on the update the new-ball button was pressed: ask for a new ball at the feet.</summary>
        public bool NewBall;
    }
}
