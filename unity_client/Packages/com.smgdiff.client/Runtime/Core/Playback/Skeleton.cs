using System;
using System.Collections.Generic;
using SMGDiff.Core.Geometry;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Core.Playback
{
    /// <summary>The joint tree the server describes in `welcome`, with its rest offsets in Unity's frame.</summary>
    public sealed class Skeleton
    {
        readonly Dictionary<string, int> indexByName = new Dictionary<string, int>();

        /// <param name="serverRestOffsets">Each joint's offset from its parent, in the server's frame.</param>
        public Skeleton(IList<string> jointNames, IList<int> parents, IList<Vec3> serverRestOffsets)
        {
            int count = jointNames.Count;
            if (parents.Count != count || serverRestOffsets.Count != count)
                throw new ArgumentException(count + " joint names, " + parents.Count + " parents and " +
                                            serverRestOffsets.Count + " rest offsets disagree");
            JointNames = new List<string>(jointNames);
            Parents = new int[count];
            RestOffsets = new Vec3[count];
            for (int joint = 0; joint < count; joint++)
            {
                // FK walks joints in order, so every parent must come before its child.
                if (parents[joint] >= joint || (parents[joint] < 0 && joint != 0))
                    throw new ArgumentException("joint " + joint + " has parent " + parents[joint] +
                                                "; joint 0 must be the root and every parent must come before its child");
                Parents[joint] = parents[joint];
                RestOffsets[joint] = Handedness.MirrorPosition(serverRestOffsets[joint]);
                indexByName[jointNames[joint]] = joint;
            }
        }

        public static Skeleton FromWelcome(Welcome welcome)
        {
            var offsets = new Vec3[welcome.JointCount];
            for (int joint = 0; joint < offsets.Length; joint++)
                offsets[joint] = new Vec3(welcome.RestOffsets[joint, 0], welcome.RestOffsets[joint, 1], welcome.RestOffsets[joint, 2]);
            return new Skeleton(welcome.JointNames, welcome.Parents, offsets);
        }

        public IReadOnlyList<string> JointNames { get; }

        /// <summary>Each joint's parent index, -1 for the root (joint 0).</summary>
        public int[] Parents { get; }

        /// <summary>Each joint's offset from its parent in the parent's frame, Unity's frame, metres.</summary>
        public Vec3[] RestOffsets { get; }

        public int JointCount => Parents.Length;

        /// <summary>The joint's index, or -1 when the server's skeleton has no joint of that name.</summary>
        public int IndexOf(string jointName) => indexByName.TryGetValue(jointName, out int index) ? index : -1;

        /// <summary>World position and rotation of every joint of a pose (forward kinematics).</summary>
        public void WorldPose(PoseFrame pose, Vec3[] positions, Quat[] rotations)
        {
            positions[0] = pose.Root;
            rotations[0] = pose.Rotations[0];
            for (int joint = 1; joint < Parents.Length; joint++)
            {
                int parent = Parents[joint];
                positions[joint] = positions[parent] + rotations[parent] * RestOffsets[joint];
                rotations[joint] = rotations[parent] * pose.Rotations[joint];
            }
        }
    }
}
