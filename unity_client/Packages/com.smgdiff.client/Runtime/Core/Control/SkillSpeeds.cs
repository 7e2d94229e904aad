using System;

namespace SMGDiff.Core.Control
{
    /// <summary>One skill's speed range in ControlFeel.speeds (m/s), a list entry so Unity can serialize it.</summary>
    [Serializable]
    public class SkillSpeeds
    {
        public string Skill;

        /// <summary>Speed of the lightest press above the deadzone.</summary>
        public double Slowest;

        /// <summary>Speed of a full press.</summary>
        public double Fastest;

        /// <summary>For Unity's serializer, which fills the fields itself (the inspector's + button).</summary>
        public SkillSpeeds()
        {
        }

        public SkillSpeeds(string skill, double slowest, double fastest)
        {
            Skill = skill;
            Slowest = slowest;
            Fastest = fastest;
        }
    }
}
