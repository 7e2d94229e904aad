using SMGDiff.Core.Geometry;

namespace SMGDiff.Core.Control
{
    /// <summary>
    /// What the input devices show this frame, as levels (held or not, stick position), read by
    /// the Unity input component. The mapper finds presses itself by comparing with the last frame,
    /// so a reader never has to track edges.
    /// </summary>
    public struct DeviceState
    {
        /// <summary>WASD / arrow keys as a vector (x right, y forward); any length, zero when none is held.</summary>
        public Vec2 Keys;

        /// <summary>Shift: full intensity with the keyboard.</summary>
        public bool SprintKey;

        /// <summary>Gamepad left stick, raw (-1 .. 1 per axis, x right, y forward).</summary>
        public Vec2 Stick;

        /// <summary>Gamepad sprint trigger 0 .. 1: pushes a stick's intensity towards 1.</summary>
        public float SprintTrigger;

        /// <summary>The most skills a table may have: each has one bit of SkillButtons.</summary>
        public const int MaxSkills = 64;

        /// <summary>
        /// The skill buttons held, one bit per skill index of the server's skill table (bit i:
        /// the button of the skill at index i); only its tapped skills have buttons.
        /// </summary>
        public ulong SkillButtons;

        /// <summary>Marks the button of the skill at `index` as held.</summary>
        public void HoldSkill(int index) => SkillButtons |= 1UL << index;

        /// <summary>Whether the button of the skill at `index` is held.</summary>
        public bool HoldsSkill(int index) => (SkillButtons >> index & 1UL) != 0;

        /// <summary>Held: each press switches between running with the ball and running off it.</summary>
        public bool OffBallToggle;

        /// <summary>Held: each press asks for a new ball at the player's feet (control.new_ball).</summary>
        public bool NewBall;

        /// <summary>Yaw of the camera in Unity's frame, degrees (0 looking along +Z, 90 along +X).</summary>
        public float CameraYawDegrees;
    }
}
