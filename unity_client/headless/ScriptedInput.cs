using System;
using System.Linq;
using SMGDiff.Core.Control;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Headless
{
    /// <summary>
    /// Input a player might give, as a function of time: every skill of the welcome in turn, an
    /// equal share of the session each, walking a slow curve with a sharp turn halfway through
    /// each share and intensity swelling from a jog to full. The skill table's idle skill (what no
    /// input plays) gets no direction and no intensity, as a player who lets go of the stick.
    /// </summary>
    sealed class ScriptedInput
    {
        const double CircleSeconds = 8.0;

        readonly string[] skills;
        readonly string idleSkill;
        readonly double shareSeconds;

        public ScriptedInput(SkillTable table, double seconds)
        {
            skills = table.Skills.Select(skill => skill.Name).ToArray();
            if (skills.Length == 0) throw new ArgumentException("the server offers no skills to play");
            idleSkill = table.Idle?.Name;
            shareSeconds = seconds / skills.Length;
        }

        public string SkillAt(double seconds)
        {
            return skills[Math.Min(skills.Length - 1, (int)(seconds / shareSeconds))];
        }

        public ControlMessage At(double seconds)
        {
            var skill = SkillAt(seconds);
            if (skill == idleSkill) return new ControlMessage { Skill = skill, Frames = 1 };
            double share = seconds / shareSeconds - Math.Floor(seconds / shareSeconds);
            double heading = 2 * Math.PI * seconds / CircleSeconds + (share >= 0.5 ? Math.PI / 2 : 0);
            return new ControlMessage
            {
                DirectionX = Math.Sin(heading),
                DirectionZ = Math.Cos(heading),
                Intensity = 0.4 + 0.6 * share,
                Skill = skill,
                Frames = 1,
            };
        }
    }
}
