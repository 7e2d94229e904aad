using System;
using System.Collections.Generic;
using SMGDiff.Core.Geometry;

namespace SMGDiff.Core.Control
{
    /// <summary>
    /// The one place that turns device state into a control message's direction, intensity and
    /// skill. Call Update once per rendered frame with the frame's duration.
    /// </summary>
    public sealed class ControlMapper
    {
        readonly HashSet<string> offeredSkills;
        readonly string fallbackSkill;

        DeviceState previous;
        float keyHeldSeconds;
        float keyIntensity;
        string tappedSkill;
        float tappedSecondsLeft;

        /// <param name="offeredSkills">`welcome.skills`: buttons for skills not listed do nothing.</param>
        public ControlMapper(ControlMappingSettings settings, IList<string> offeredSkills)
        {
            if (offeredSkills == null || offeredSkills.Count == 0)
                throw new ArgumentException("the server offered no skills; a control needs one", nameof(offeredSkills));
            Settings = settings;
            this.offeredSkills = new HashSet<string>(offeredSkills);
            fallbackSkill = offeredSkills[0];
        }

        /// <summary>What a press means; may be swapped between updates (a designer editing it while playing).</summary>
        public ControlMappingSettings Settings { get; set; }

        /// <summary>True after the off-the-ball button switched running to the `move` skill.</summary>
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

            bool pressed = Tap(state.Shoot, previous.Shoot, Skills.Shoot, Settings.ShootSeconds)
                           | Tap(state.Trick, previous.Trick, Skills.Trick, Settings.TrickSeconds)
                           | Tap(state.Celebrate, previous.Celebrate, Skills.Celebrate, Settings.CelebrateSeconds);
            if (pressed || tappedSkill == null || HeldButton(state, tappedSkill)) return;
            tappedSecondsLeft -= deltaSeconds;
            if (tappedSecondsLeft <= 0f) tappedSkill = null;
        }

        bool Tap(bool held, bool wasHeld, string skill, float seconds)
        {
            if (!held || wasHeld || !offeredSkills.Contains(skill)) return false;
            tappedSkill = skill;
            tappedSecondsLeft = seconds;
            return true;
        }

        static bool HeldButton(DeviceState state, string skill)
        {
            switch (skill)
            {
                case Skills.Shoot: return state.Shoot;
                case Skills.Trick: return state.Trick;
                case Skills.Celebrate: return state.Celebrate;
                default: return false;
            }
        }

        string CurrentSkill(bool moving)
        {
            if (tappedSkill != null) return tappedSkill;
            string locomotion = !moving ? Skills.Stand : OffBall ? Skills.Move : Skills.Dribble;
            return offeredSkills.Contains(locomotion) ? locomotion : fallbackSkill;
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
