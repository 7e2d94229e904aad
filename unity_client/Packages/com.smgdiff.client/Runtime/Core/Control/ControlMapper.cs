using System;
using SMGDiff.Core.Geometry;

namespace SMGDiff.Core.Control
{
    /// <summary>
    /// The one place that turns device state into a control message's direction, intensity and
    /// skill. Call Update once per rendered frame with the frame's duration.
    /// </summary>
    public sealed class ControlMapper
    {
        readonly SkillTable skills;
        readonly string fallbackSkill;

        DeviceState previous;
        float keyHeldSeconds;
        float keyIntensity;
        SkillSpec tappedSkill;
        float tappedSecondsLeft;

        /// <param name="skills">The session's skills (SkillTable.FromWelcome): which skill no input, a
        /// pressed direction and each skill button play.</param>
        public ControlMapper(ControlMappingSettings settings, SkillTable skills)
        {
            if (skills == null || skills.Skills.Count == 0)
                throw new ArgumentException("the server offered no skills; a control needs one", nameof(skills));
            Settings = settings;
            this.skills = skills;
            fallbackSkill = skills.Skills[0].Name;
        }

        /// <summary>What a press means; may be swapped between updates (a designer editing it while playing).</summary>
        public ControlMappingSettings Settings { get; set; }

        /// <summary>True after the off-the-ball button switched running to the table's run off the ball.</summary>
        public bool OffBall { get; private set; }

        public ControlInput Update(DeviceState state, float deltaSeconds)
        {
            UpdateSkillButtons(state, deltaSeconds);
            bool newBall = state.NewBall && !previous.NewBall;

            Vec2 local;
            float intensity;
            if (state.Keys.Length > 0f)
            {
                local = state.Keys.Normalized;
                intensity = KeyboardIntensity(state.SprintKey, deltaSeconds);
            }
            else
            {
                keyHeldSeconds = 0f;
                keyIntensity = 0f;
                intensity = StickIntensity(state.Stick, state.SprintTrigger);
                local = intensity > 0f ? state.Stick.Normalized : Vec2.Zero;
            }
            previous = state;

            return new ControlInput
            {
                Direction = intensity > 0f ? ServerDirection(local, state.CameraYawDegrees) : Vec2.Zero,
                Intensity = intensity,
                Skill = CurrentSkill(intensity > 0f),
                NewBall = newBall,
            };
        }

        /// <summary>
        /// A stick position (x right, y forward, as seen from the camera) on the server's ground:
        /// turned by the camera's yaw into Unity's world, then mirrored into the server's frame.
        /// </summary>
        public static Vec2 ServerDirection(Vec2 cameraRelative, float cameraYawDegrees)
        {
            double yaw = cameraYawDegrees * Math.PI / 180.0;
            float cos = (float)Math.Cos(yaw), sin = (float)Math.Sin(yaw);
            // Unity's camera right is (cos, -sin) and forward (sin, cos) on the (x, z) ground.
            var unityWorld = new Vec2(cameraRelative.X * cos + cameraRelative.Y * sin,
                                      -cameraRelative.X * sin + cameraRelative.Y * cos);
            return Handedness.MirrorGroundDirection(unityWorld);
        }

        float KeyboardIntensity(bool sprint, float deltaSeconds)
        {
            bool justPressed = keyHeldSeconds == 0f;
            keyHeldSeconds += deltaSeconds;
            float ramp = Smoothstep(Settings.KeyRampSeconds > 0f ? keyHeldSeconds / Settings.KeyRampSeconds : 1f);
            float target = sprint
                ? Settings.SprintIntensity
                : Settings.KeyTapIntensity + (Settings.KeyHeldIntensity - Settings.KeyTapIntensity) * ramp;
            // A press answers at once with the tap intensity; from there it eases towards the
            // target, so holding on or pressing Shift never jumps.
            if (justPressed) keyIntensity = Settings.KeyTapIntensity;
            keyIntensity += (target - keyIntensity) * HalflifeBlend(deltaSeconds, Settings.KeyIntensityHalflife);
            return Clamp01(keyIntensity);
        }

        float StickIntensity(Vec2 stick, float sprintTrigger)
        {
            float magnitude = stick.Length;
            float span = Settings.StickOuterDeadzone - Settings.StickInnerDeadzone;
            if (magnitude <= Settings.StickInnerDeadzone || span <= 0f) return 0f;
            // Radial: the deadzone is a circle, so diagonals are as sensitive as the axes and the
            // remapped magnitude starts from 0 at the deadzone's edge instead of jumping.
            float pushed = Clamp01((magnitude - Settings.StickInnerDeadzone) / span);
            float intensity = (float)Math.Pow(pushed, Settings.StickResponseExponent);
            return intensity + (1f - intensity) * Clamp01(sprintTrigger);
        }

        void UpdateSkillButtons(DeviceState state, float deltaSeconds)
        {
            if (state.OffBallToggle && !previous.OffBallToggle) OffBall = !OffBall;

            // A press starts its skill's tap (of two on one frame, the later skill in the table).
            bool pressed = false;
            foreach (SkillSpec skill in skills.Tapped)
            {
                if (!state.HoldsSkill(skill.Index) || previous.HoldsSkill(skill.Index)) continue;
                tappedSkill = skill;
                tappedSecondsLeft = skill.TapSeconds;
                pressed = true;
            }
            if (pressed || tappedSkill == null || state.HoldsSkill(tappedSkill.Index)) return;
            tappedSecondsLeft -= deltaSeconds;
            if (tappedSecondsLeft <= 0f) tappedSkill = null;
        }

        string CurrentSkill(bool moving)
        {
            if (tappedSkill != null) return tappedSkill.Name;
            SkillSpec locomotion = moving ? skills.Run(!OffBall) : skills.Idle;
            return locomotion?.Name ?? fallbackSkill;
        }

        /// <summary>The share of the way to a target covered in deltaSeconds by a decay with this halflife.</summary>
        static float HalflifeBlend(float deltaSeconds, float halflife) =>
            halflife > 0f ? 1f - (float)Math.Pow(2.0, -deltaSeconds / halflife) : 1f;

        static float Smoothstep(float t)
        {
            t = Clamp01(t);
            return t * t * (3f - 2f * t);
        }

        static float Clamp01(float value) => value < 0f ? 0f : value > 1f ? 1f : value;
    }
}
