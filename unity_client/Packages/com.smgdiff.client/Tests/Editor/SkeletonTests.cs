using NUnit.Framework;
using SMGDiff.Core.Geometry;
using SMGDiff.Core.Playback;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Tests
{
    [TestFixture]
    public class SkeletonTests
    {
        // pelvis -> l_hip -> l_knee, pelvis -> spine: a small tree in the server's frame (left is +X).
        static readonly string[] Names = { "pelvis", "l_hip", "spine1", "l_knee" };
        static readonly int[] Parents = { -1, 0, 0, 1 };
        static readonly Vec3[] ServerOffsets =
        {
            new Vec3(0f, 0f, 0f), new Vec3(0.085f, -0.085f, 0f), new Vec3(0f, 0.105f, -0.015f), new Vec3(0.015f, -0.39f, 0.005f),
        };

        [Test]
        public void RestOffsetsAreConvertedToUnity()
        {
            var skeleton = new Skeleton(Names, Parents, ServerOffsets);
            HandednessTests.AssertVec(new Vec3(-0.085f, -0.085f, 0f), skeleton.RestOffsets[1]);
            Assert.AreEqual(3, skeleton.IndexOf("l_knee"));
            Assert.AreEqual(-1, skeleton.IndexOf("tail"));
        }

        [Test]
        public void RestPoseSumsTheOffsets()
        {
            var skeleton = new Skeleton(Names, Parents, ServerOffsets);
            var pose = new PoseFrame(4) { Root = new Vec3(1f, 0.9f, 2f) };
            var positions = new Vec3[4];
            var rotations = new Quat[4];
            skeleton.WorldPose(pose, positions, rotations);
            HandednessTests.AssertVec(new Vec3(1f - 0.085f - 0.015f, 0.9f - 0.085f - 0.39f, 2.005f), positions[3]);
        }

        // Forward kinematics in the server's frame, then converted, equals converting the pose and
        // the skeleton first: the quaternion rule and the position rule fit together.
        [Test]
        public void ForwardKinematicsCommutesWithTheConversion()
        {
            var random = new System.Random(3);
            var serverPose = new PoseFrame(4) { Root = new Vec3(0.4f, 0.95f, -1.2f) };
            for (int joint = 0; joint < 4; joint++) serverPose.Rotations[joint] = HandednessTests.RandomRotation(random);

            // Skeleton mirrors the offsets it is given; mirrored ones come out as the server's own.
            var premirrored = new Vec3[4];
            for (int joint = 0; joint < 4; joint++) premirrored[joint] = Handedness.MirrorPosition(ServerOffsets[joint]);
            var serverSkeleton = new Skeleton(Names, Parents, premirrored);
            var serverPositions = new Vec3[4];
            serverSkeleton.WorldPose(serverPose, serverPositions, new Quat[4]);

            var unityPose = new PoseFrame(4) { Root = Handedness.MirrorPosition(serverPose.Root) };
            for (int joint = 0; joint < 4; joint++) unityPose.Rotations[joint] = Handedness.MirrorRotation(serverPose.Rotations[joint]);
            var unityPositions = new Vec3[4];
            new Skeleton(Names, Parents, ServerOffsets).WorldPose(unityPose, unityPositions, new Quat[4]);

            for (int joint = 0; joint < 4; joint++)
                HandednessTests.AssertVec(Handedness.MirrorPosition(serverPositions[joint]), unityPositions[joint]);
        }

        [Test]
        public void AParentAfterItsChildIsRefused()
        {
            Assert.Throws<System.ArgumentException>(() => new Skeleton(Names, new[] { -1, 3, 0, 1 }, ServerOffsets));
        }

        [Test]
        public void FramesAreConvertedToUnityAndKeepTheirNumbersAndSeams()
        {
            var message = new Frames
            {
                StartFrame = 45,
                Count = 2,
                Skill = "shoot",
                Root = new FloatArray(new[] { 2, 3 }, new[] { 1f, 0.9f, 2f, 1.1f, 0.9f, 2f }),
                Rotations = new FloatArray(new[] { 2, 1, 4 }, new[] { 0.9f, 0.1f, 0.3f, -0.2f, 1f, 0f, 0f, 0f }),
                Joints = FloatArray.Zeros(2, 1, 3),
                Ball = new FloatArray(new[] { 2, 3 }, new[] { 0.5f, 0.11f, 0f, 0.6f, 0.11f, 0f }),
                BallControl = new FloatArray(new[] { 2 }, new[] { 1f, 0.5f }),
                Contacts = new FloatArray(new[] { 2, 6 }, new[] { 1f, 0f, 1f, 0f, 0f, 0f, 0f, 1f, 0f, 1f, 0f, 1f }),
                Seams = new[] { 1 },
            };
            PoseFrame[] frames = FrameConversion.ToUnity(message);
            Assert.AreEqual(2, frames.Length);
            Assert.AreEqual(45, frames[0].Index);
            Assert.AreEqual(46, frames[1].Index);
            Assert.IsFalse(frames[0].IsSeam);
            Assert.IsTrue(frames[1].IsSeam);
            HandednessTests.AssertVec(new Vec3(-1.1f, 0.9f, 2f), frames[1].Root);
            HandednessTests.AssertVec(new Vec3(-0.5f, 0.11f, 0f), frames[0].Ball);
            HandednessTests.AssertQuat(new Quat(0.9f, 0.1f, -0.3f, 0.2f), frames[0].Rotations[0]);
            Assert.AreEqual(0.5f, frames[1].BallControl);
            Assert.AreEqual(1f, frames[1].Contacts[PoseFrame.RightFootBall]);
            Assert.AreEqual("shoot", frames[1].Skill);
        }

        [Test]
        public void TrajectoryRowsAreConvertedToUnity()
        {
            float heading = 0.6f;
            var rows = new FloatArray(new[] { 1, 4 }, new[] { 2f, 3f, (float)System.Math.Sin(heading), (float)System.Math.Cos(heading) });
            TrajectoryPath path = TrajectoryPath.FromServer(90, rows);
            Assert.AreEqual(90, path.FirstFrame);
            HandednessTests.AssertVec(new Vec3(-2f, 0f, 3f), path.Points[0]);
            Assert.AreEqual(-heading, path.Headings[0], 1e-5f);
        }
    }
}
