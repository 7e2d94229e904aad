using System;
using NUnit.Framework;
using SMGDiff.Core.Geometry;

namespace SMGDiff.Tests
{
    /// <summary>Server (right-handed) to Unity (left-handed) conversion: PROTOCOL.md section 4.</summary>
    [TestFixture]
    public class HandednessTests
    {
        const float Tolerance = 1e-5f;
        static readonly float Half = (float)Math.Sqrt(0.5);

        [TestCase(1f, 2f, 3f, -1f, 2f, 3f)]
        [TestCase(-0.25f, 0f, -4f, 0.25f, 0f, -4f)]
        [TestCase(0f, 0.9f, 0f, 0f, 0.9f, 0f)]
        public void PositionsNegateX(float x, float y, float z, float ux, float uy, float uz)
        {
            AssertVec(new Vec3(ux, uy, uz), Handedness.MirrorPosition(new Vec3(x, y, z)));
        }

        // A quarter turn about +Y turns the server's +Z to +X (the character's left); in Unity the
        // same motion turns +Z to -X, a quarter turn the other way round.
        [Test]
        public void QuarterTurnAboutYReversesItsSense()
        {
            var server = new Quat(Half, 0f, Half, 0f);
            Quat unity = Handedness.MirrorRotation(server);
            AssertQuat(new Quat(Half, 0f, -Half, 0f), unity);
            AssertVec(new Vec3(1f, 0f, 0f), server * new Vec3(0f, 0f, 1f));
            AssertVec(new Vec3(-1f, 0f, 0f), unity * new Vec3(0f, 0f, 1f));
        }

        // The mirror plane contains X's normal: a turn about X keeps its quaternion; turns about Y and Z flip.
        [TestCase(0.9f, 0.1f, 0.3f, -0.2f, 0.9f, 0.1f, -0.3f, 0.2f)]
        [TestCase(0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, -0.5f, -0.5f)]
        [TestCase(0f, 1f, 0f, 0f, 0f, 1f, 0f, 0f)]
        public void QuaternionsKeepWAndXNegateYAndZ(float w, float x, float y, float z, float uw, float ux, float uy, float uz)
        {
            AssertQuat(new Quat(uw, ux, uy, uz), Handedness.MirrorRotation(new Quat(w, x, y, z)));
        }

        [TestCase(0.5f, -0.5f)]
        [TestCase(-3f, 3f)]
        [TestCase(0f, 0f)]
        public void HeadingsChangeSign(float server, float unity)
        {
            Assert.AreEqual(unity, Handedness.MirrorHeading(server), Tolerance);
        }

        // The heading rule and the quaternion rule agree: a heading h is the turn (cos h/2, 0, sin h/2, 0).
        [TestCase(0.7f)]
        [TestCase(-2.4f)]
        public void HeadingMatchesTheMirroredYawQuaternion(float heading)
        {
            Quat unityYaw = Handedness.MirrorRotation(Quat.AxisAngle(new Vec3(0f, 1f, 0f), heading));
            Vec3 forward = unityYaw * new Vec3(0f, 0f, 1f);
            Assert.AreEqual(Handedness.MirrorHeading(heading), (float)Math.Atan2(forward.X, forward.Z), Tolerance);
        }

        [Test]
        public void GroundDirectionsNegateX()
        {
            Vec2 unity = Handedness.MirrorGroundDirection(new Vec2(0.6f, 0.8f));
            Assert.AreEqual(-0.6f, unity.X, Tolerance);
            Assert.AreEqual(0.8f, unity.Y, Tolerance);
        }

        // What makes the rules right: converting then rotating equals rotating then converting, and
        // converting a product equals the product of the converted rotations.
        [Test]
        public void ConversionCommutesWithRotationAndComposition()
        {
            var random = new Random(7);
            for (int trial = 0; trial < 100; trial++)
            {
                Quat a = RandomRotation(random), b = RandomRotation(random);
                var v = new Vec3(Next(random), Next(random), Next(random));
                AssertVec(Handedness.MirrorPosition(a * v), Handedness.MirrorRotation(a) * Handedness.MirrorPosition(v));
                AssertQuat(Handedness.MirrorRotation(a * b), Handedness.MirrorRotation(a) * Handedness.MirrorRotation(b));
            }
        }

        [Test]
        public void ConvertingTwiceGivesBackTheOriginal()
        {
            var q = new Quat(0.1f, 0.7f, -0.7f, 0.1f);
            var p = new Vec3(0.3f, -1f, 2f);
            AssertQuat(q, Handedness.MirrorRotation(Handedness.MirrorRotation(q)));
            AssertVec(p, Handedness.MirrorPosition(Handedness.MirrorPosition(p)));
        }

        internal static Quat RandomRotation(Random random) =>
            new Quat(Next(random), Next(random), Next(random), Next(random)).Normalized;

        static float Next(Random random) => (float)(random.NextDouble() * 2 - 1);

        internal static void AssertVec(Vec3 expected, Vec3 actual, float tolerance = Tolerance)
        {
            Assert.AreEqual(expected.X, actual.X, tolerance, "x of " + actual);
            Assert.AreEqual(expected.Y, actual.Y, tolerance, "y of " + actual);
            Assert.AreEqual(expected.Z, actual.Z, tolerance, "z of " + actual);
        }

        internal static void AssertQuat(Quat expected, Quat actual, float tolerance = Tolerance)
        {
            Assert.AreEqual(expected.W, actual.W, tolerance, "w of " + actual);
            Assert.AreEqual(expected.X, actual.X, tolerance, "x of " + actual);
            Assert.AreEqual(expected.Y, actual.Y, tolerance, "y of " + actual);
            Assert.AreEqual(expected.Z, actual.Z, tolerance, "z of " + actual);
        }
    }
}
