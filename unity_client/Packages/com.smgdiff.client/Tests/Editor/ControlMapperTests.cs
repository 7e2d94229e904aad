using System;
using NUnit.Framework;
using SMGDiff.Core.Control;
using SMGDiff.Core.Geometry;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    [TestFixture]
    public class ControlMapperTests
    {
        const float Tolerance = 1e-4f;
        static readonly SkillTable AllSkills = SkillTable.Builtin;

        ControlMappingSettings settings;
        ControlMapper mapper;

        [SetUp]
        public void CreateMapper()
        {
            settings = new ControlMappingSettings();
            mapper = new ControlMapper(settings, AllSkills);
        }

        static DeviceState StickAt(float x, float y) => new DeviceState { Stick = new Vec2(x, y) };
        static DeviceState KeysAt(float x, float y) => new DeviceState { Keys = new Vec2(x, y) };

        /// <summary>`state` with the button of `skill` (of `table`, the built-in one by default) held.</summary>
        static DeviceState Pressing(string skill, DeviceState state = default(DeviceState), SkillTable table = null)
        {
            state.HoldSkill((table ?? AllSkills).Find(skill).Index);
            return state;
        }

        [TestCase(0f, 0f)]
        [TestCase(0.1f, 0f)]
        [TestCase(0.1f, -0.1f)]
        [TestCase(0f, 0.15f)]
        public void StickInsideTheDeadzoneIsNoInput(float x, float y)
        {
            ControlInput input = mapper.Update(StickAt(x, y), 1f / 60f);
            Assert.AreEqual(0f, input.Intensity);
            Assert.AreEqual(Vec2.Zero, input.Direction);
            Assert.AreEqual("stand", input.Skill);
        }

        [Test]
        public void StickIntensityStartsFromZeroAtTheDeadzoneEdgeAndFollowsTheCurve()
        {
            float justPast = mapper.Update(StickAt(settings.StickInnerDeadzone + 0.01f, 0f), 0.016f).Intensity;
            Assert.That(justPast, Is.InRange(0.000001f, 0.01f));

            float magnitude = 0.55f;
            float pushed = (magnitude - settings.StickInnerDeadzone) / (settings.StickOuterDeadzone - settings.StickInnerDeadzone);
            float expected = (float)Math.Pow(pushed, settings.StickResponseExponent);
            Assert.AreEqual(expected, mapper.Update(StickAt(0f, magnitude), 0.016f).Intensity, Tolerance);
        }

        [TestCase(0.96f, 0f)]
        [TestCase(0f, -1f)]
        [TestCase(0.7071f, 0.7071f)]
        public void StickPastTheOuterDeadzoneIsFullIntensity(float x, float y)
        {
            Assert.AreEqual(1f, mapper.Update(StickAt(x, y), 0.016f).Intensity, Tolerance);
        }

        // A radial deadzone: the same push gives the same intensity in every direction.
        [Test]
        public void StickDiagonalsAreAsStrongAsAxes()
        {
            float axis = mapper.Update(StickAt(0.6f, 0f), 0.016f).Intensity;
            float diagonal = mapper.Update(StickAt(0.6f * 0.70710678f, 0.6f * 0.70710678f), 0.016f).Intensity;
            Assert.AreEqual(axis, diagonal, Tolerance);
        }

        [Test]
        public void StickDirectionIsUnitLengthWhateverThePush()
        {
            ControlInput input = mapper.Update(StickAt(0.3f, 0.4f), 0.016f);
            Assert.AreEqual(1f, input.Direction.Length, Tolerance);
        }

        [Test]
        public void SprintTriggerPushesAStickTowardsFullIntensity()
        {
            float light = mapper.Update(StickAt(0f, 0.4f), 0.016f).Intensity;
            var sprinting = StickAt(0f, 0.4f);
            sprinting.SprintTrigger = 0.5f;
            float pushed = mapper.Update(sprinting, 0.016f).Intensity;
            Assert.AreEqual(light + (1f - light) * 0.5f, pushed, Tolerance);
        }

        [Test]
        public void KeyboardDiagonalsAreUnitLengthAndAsStrongAsOneKey()
        {
            ControlInput forward = mapper.Update(KeysAt(0f, 1f), 0.016f);
            CreateMapper();
            ControlInput diagonal = mapper.Update(KeysAt(1f, 1f), 0.016f);
            Assert.AreEqual(1f, diagonal.Direction.Length, Tolerance);
            Assert.AreEqual(forward.Intensity, diagonal.Intensity, Tolerance);
            // Forward-right with the camera looking along +Z is Unity (+x, +z), the server's (-x, +z).
            Assert.AreEqual(-0.70710678f, diagonal.Direction.X, Tolerance);
            Assert.AreEqual(0.70710678f, diagonal.Direction.Y, Tolerance);
        }

        [Test]
        public void KeyboardAnswersAtOnceThenRampsSmoothlyWhileHeld()
        {
            const float dt = 1f / 60f;
            float first = mapper.Update(KeysAt(0f, 1f), dt).Intensity;
            Assert.AreEqual(settings.KeyTapIntensity, first, 0.01f);

            float previous = first, largestStep = 0f;
            for (int frame = 0; frame < 180; frame++)
            {
                float now = mapper.Update(KeysAt(0f, 1f), dt).Intensity;
                Assert.GreaterOrEqual(now, previous - 1e-6f, "a held key never loses intensity");
                largestStep = Math.Max(largestStep, now - previous);
                previous = now;
            }
            Assert.AreEqual(settings.KeyHeldIntensity, previous, 0.01f);
            Assert.Less(largestStep, 0.02f, "the ramp has no jumps at 60 Hz");
        }

        [Test]
        public void ShiftRaisesKeyboardIntensitySmoothlyToSprint()
        {
            const float dt = 1f / 60f;
            for (int frame = 0; frame < 120; frame++) mapper.Update(KeysAt(0f, 1f), dt);
            float held = mapper.Update(KeysAt(0f, 1f), dt).Intensity;

            var sprint = KeysAt(0f, 1f);
            sprint.SprintKey = true;
            float afterOneFrame = mapper.Update(sprint, dt).Intensity;
            Assert.Greater(afterOneFrame, held);
            Assert.Less(afterOneFrame - held, 0.05f, "Shift eases in, it does not jump");
            float afterHalflife = held;
            for (float t = dt; t < settings.KeyIntensityHalflife - 1e-4f; t += dt) afterHalflife = mapper.Update(sprint, dt).Intensity;
            Assert.AreEqual(held + (settings.SprintIntensity - held) * 0.5f, afterHalflife, 0.03f);
            for (int frame = 0; frame < 60; frame++) afterHalflife = mapper.Update(sprint, dt).Intensity;
            Assert.AreEqual(settings.SprintIntensity, afterHalflife, 0.01f);
        }

        // The ramp is in seconds, not frames: the same hold gives the same intensity at any frame rate.
        [TestCase(24)]
        [TestCase(60)]
        [TestCase(144)]
        public void KeyboardRampDoesNotDependOnTheFrameRate(int hz)
        {
            var reference = new ControlMapper(settings, AllSkills);
            for (int frame = 0; frame < 1000; frame++) reference.Update(KeysAt(0f, 1f), 0.0005f);
            float expected = reference.Update(KeysAt(0f, 1f), 0.0005f).Intensity;

            float dt = 1f / hz, intensity = 0f;
            for (float t = 0f; t < 0.5f - 1e-4f; t += dt) intensity = mapper.Update(KeysAt(0f, 1f), dt).Intensity;
            Assert.AreEqual(expected, intensity, 0.03f);
        }

        [Test]
        public void ReleasingTheKeysStopsAtOnce()
        {
            for (int frame = 0; frame < 30; frame++) mapper.Update(KeysAt(0f, 1f), 0.016f);
            ControlInput released = mapper.Update(new DeviceState(), 0.016f);
            Assert.AreEqual(0f, released.Intensity);
            Assert.AreEqual(Vec2.Zero, released.Direction);
            Assert.AreEqual("stand", released.Skill);
            Assert.AreEqual(settings.KeyTapIntensity, mapper.Update(KeysAt(0f, 1f), 0.016f).Intensity, 0.01f,
                            "a new press starts from the tap intensity again");
        }

        [Test]
        public void KeyboardWinsOverTheStick()
        {
            var both = new DeviceState { Keys = new Vec2(0f, 1f), Stick = new Vec2(1f, 0f) };
            ControlInput input = mapper.Update(both, 0.016f);
            Assert.AreEqual(0f, input.Direction.X, Tolerance);
            Assert.AreEqual(1f, input.Direction.Y, Tolerance);
        }

        // Forward is where the camera looks. Yaw 90 looks along Unity +X, which is the server's -X.
        [TestCase(0f, 0f, 1f, 0f, 1f)]
        [TestCase(0f, 1f, 0f, -1f, 0f)]
        [TestCase(90f, 0f, 1f, -1f, 0f)]
        [TestCase(90f, 1f, 0f, 0f, -1f)]
        [TestCase(180f, 0f, 1f, 0f, -1f)]
        [TestCase(-45f, 0f, 1f, 0.70710678f, 0.70710678f)]
        public void DirectionIsRelativeToTheCamera(float yaw, float stickX, float stickY, float serverX, float serverZ)
        {
            var state = StickAt(stickX, stickY);
            state.CameraYawDegrees = yaw;
            ControlInput input = mapper.Update(state, 0.016f);
            Assert.AreEqual(serverX, input.Direction.X, Tolerance);
            Assert.AreEqual(serverZ, input.Direction.Y, Tolerance);
        }

        [Test]
        public void MovingDribblesAndTheToggleRunsOffTheBall()
        {
            Assert.AreEqual("dribble", mapper.Update(StickAt(0f, 1f), 0.016f).Skill);
            var toggle = StickAt(0f, 1f);
            toggle.OffBallToggle = true;
            Assert.AreEqual("move", mapper.Update(toggle, 0.016f).Skill);
            Assert.AreEqual("move", mapper.Update(toggle, 0.016f).Skill, "holding the toggle does not switch back");
            Assert.AreEqual("move", mapper.Update(StickAt(0f, 1f), 0.016f).Skill);
            Assert.AreEqual("dribble", mapper.Update(toggle, 0.016f).Skill);
        }

        [Test]
        public void TappedShootPlaysForItsTableDurationThenRunningResumes()
        {
            const float dt = 0.05f;
            Assert.AreEqual("shoot", mapper.Update(Pressing("shoot", StickAt(0f, 1f)), dt).Skill);
            int shootFrames = 1;
            while (mapper.Update(StickAt(0f, 1f), dt).Skill == "shoot") shootFrames++;
            Assert.AreEqual(AllSkills.Find("shoot").TapSeconds, shootFrames * dt, dt + 1e-4f);
        }

        [Test]
        public void HeldTrickKeepsPlaying()
        {
            var held = Pressing("trick");
            for (int frame = 0; frame < 200; frame++) Assert.AreEqual("trick", mapper.Update(held, 0.05f).Skill);
        }

        [Test]
        public void ALaterTapReplacesTheSkillPlaying()
        {
            mapper.Update(Pressing("celebrate"), 0.016f);
            Assert.AreEqual("shoot", mapper.Update(Pressing("shoot"), 0.016f).Skill);
        }

        [Test]
        public void TheNewBallButtonAsksOncePerPress()
        {
            var pressed = new DeviceState { NewBall = true };
            Assert.IsTrue(mapper.Update(pressed, 1f / 60).NewBall);
            Assert.IsFalse(mapper.Update(pressed, 1f / 60).NewBall, "held: no second ball");
            Assert.IsFalse(mapper.Update(new DeviceState(), 1f / 60).NewBall);
            Assert.IsTrue(mapper.Update(pressed, 1f / 60).NewBall, "pressed again: another");
        }

        [Test]
        public void SkillsTheServerDoesNotOfferAreNeverSent()
        {
            var offered = SkillTable.Builtin.Only(new[] { "move", "shoot" });
            var few = new ControlMapper(settings, offered);
            Assert.AreEqual("move", few.Update(new DeviceState(), 0.016f).Skill, "no stand to fall back on: the first skill offered");
            Assert.AreEqual("move", few.Update(StickAt(0f, 1f), 0.016f).Skill, "no dribble: the first skill offered");
            Assert.AreEqual("shoot", few.Update(new DeviceState { SkillButtons = ~0UL }, 0.016f).Skill, "every button held: shoot's is the only one");
        }

        [Test]
        public void ASkillTheServerAddsIsPlayedByItsButtonForItsSeconds()
        {
            var table = SkillTable.FromValue(Json.Parse(
                "[{\"name\": \"stand\", \"index\": 0, \"on_ball\": true, \"input\": \"idle\"}," +
                " {\"name\": \"dribble\", \"index\": 1, \"on_ball\": true, \"input\": \"run\"}," +
                " {\"name\": \"header\", \"index\": 2, \"display\": \"Header\", \"on_ball\": true, \"input\": \"tap\", \"tap_seconds\": 0.5}," +
                " {\"name\": \"slide\", \"index\": 3, \"on_ball\": true, \"input\": \"lasso\"}]"));
            var custom = new ControlMapper(settings, table);
            const float dt = 0.05f;
            Assert.AreEqual("header", custom.Update(Pressing("header", StickAt(0f, 1f), table), dt).Skill);
            int frames = 1;
            while (custom.Update(StickAt(0f, 1f), dt).Skill == "header") frames++;
            Assert.AreEqual(0.5f, frames * dt, dt + 1e-4f);
            Assert.AreEqual("dribble", custom.Update(StickAt(0f, 1f), dt).Skill);
            Assert.AreEqual("stand", custom.Update(Pressing("slide", default(DeviceState), table), dt).Skill,
                            "an input this client does not know has no button");
        }

        [Test]
        public void AServerWithoutSkillsIsRefused()
        {
            Assert.Throws<ArgumentException>(() => new ControlMapper(settings, SkillTable.Builtin.Only(new string[0])));
        }
    }
}
