using System.Collections.Generic;
using SMGDiff.Core.Geometry;
using SMGDiff.Core.Playback;
using SMGDiff.Core.Session;
using UnityEngine;

namespace SMGDiff.Unity
{
    /// <summary>
    /// Plays the motion on your own Humanoid character. Put it on a character whose Animator has
    /// a Humanoid avatar (no controller needed), facing +Z. SMPL's rest pose is a T-pose, so each
    /// bone's world rotation is the joint's world rotation applied to the bone's own T-pose
    /// rotation, which is read from the avatar (its humanDescription skeleton, the T-pose the
    /// avatar was configured with), not from the bones as instantiated: a rig modelled in an
    /// A-pose would otherwise play with its arms off by the A-pose's angle. The
    /// hips follow the root; only their height is scaled to the character's leg length, so the
    /// feet stay where the model put them relative to the ball.
    /// </summary>
    [RequireComponent(typeof(Animator))]
    public sealed class HumanoidRetarget : MonoBehaviour
    {
        public SessionClient Client;

        // SMPL joints and their Humanoid bones, in SMPL order (parents first). l_hand and r_hand
        // are finger bases in SMPL; Humanoid hands end at the wrist, so they have no bone.
        static readonly KeyValuePair<string, HumanBodyBones>[] BoneOfJoint =
        {
            Pair("pelvis", HumanBodyBones.Hips), Pair("l_hip", HumanBodyBones.LeftUpperLeg), Pair("r_hip", HumanBodyBones.RightUpperLeg),
            Pair("spine1", HumanBodyBones.Spine), Pair("l_knee", HumanBodyBones.LeftLowerLeg), Pair("r_knee", HumanBodyBones.RightLowerLeg),
            Pair("spine2", HumanBodyBones.Chest), Pair("l_ankle", HumanBodyBones.LeftFoot), Pair("r_ankle", HumanBodyBones.RightFoot),
            Pair("spine3", HumanBodyBones.UpperChest), Pair("l_foot", HumanBodyBones.LeftToes), Pair("r_foot", HumanBodyBones.RightToes),
            Pair("neck", HumanBodyBones.Neck), Pair("l_collar", HumanBodyBones.LeftShoulder), Pair("r_collar", HumanBodyBones.RightShoulder),
            Pair("head", HumanBodyBones.Head), Pair("l_shoulder", HumanBodyBones.LeftUpperArm), Pair("r_shoulder", HumanBodyBones.RightUpperArm),
            Pair("l_elbow", HumanBodyBones.LeftLowerArm), Pair("r_elbow", HumanBodyBones.RightLowerArm),
            Pair("l_wrist", HumanBodyBones.LeftHand), Pair("r_wrist", HumanBodyBones.RightHand),
        };

        struct BoundBone
        {
            public int Joint;
            public Transform Bone;
            /// <summary>The bone's rest rotation relative to the character.</summary>
            public Quaternion Rest;
        }

        readonly List<BoundBone> bones = new List<BoundBone>();
        Transform hips;
        float hipHeightScale = 1f;
        Vec3[] jointPositions;
        Quat[] jointRotations;

        static KeyValuePair<string, HumanBodyBones> Pair(string joint, HumanBodyBones bone) => new KeyValuePair<string, HumanBodyBones>(joint, bone);

        void Start()
        {
            if (Client != null && Client.Session != null) Client.Session.SessionStarted += Bind;
        }

        void OnDestroy()
        {
            if (Client != null && Client.Session != null) Client.Session.SessionStarted -= Bind;
        }

        void Bind(ClientSession session)
        {
            var animator = GetComponent<Animator>();
            if (!animator.isHuman)
            {
                Debug.LogError(name + ": HumanoidRetarget needs an Animator with a Humanoid avatar.", this);
                enabled = false;
                return;
            }
            if (bones.Count > 0) return;  // the character's rest pose is read once; later sessions reuse it
            Skeleton skeleton = session.Skeleton;
            Dictionary<string, Quaternion> tPose = TPoseLocalRotations(animator.avatar);
            foreach (var pair in BoneOfJoint)
            {
                int joint = skeleton.IndexOf(pair.Key);
                Transform bone = animator.GetBoneTransform(pair.Value);
                if (joint < 0 || bone == null) continue;  // optional bones (UpperChest, Toes) may be missing
                bones.Add(new BoundBone { Joint = joint, Bone = bone, Rest = RestRotation(bone, tPose) });
            }
            hips = animator.GetBoneTransform(HumanBodyBones.Hips);
            Transform foot = animator.GetBoneTransform(HumanBodyBones.LeftFoot);
            jointPositions = new Vec3[skeleton.JointCount];
            jointRotations = new Quat[skeleton.JointCount];
            session.Skeleton.WorldPose(new PoseFrame(skeleton.JointCount), jointPositions, jointRotations);
            int ankle = skeleton.IndexOf("l_ankle");
            float modelLeg = ankle >= 0 ? -jointPositions[ankle].Y : 0f;
            float characterLeg = hips.position.y - foot.position.y;
            if (modelLeg > 0f && characterLeg > 0f) hipHeightScale = characterLeg / modelLeg;
        }

        /// <summary>Each bone's local rotation in the avatar's T-pose, by transform name.</summary>
        static Dictionary<string, Quaternion> TPoseLocalRotations(Avatar avatar)
        {
            var rotations = new Dictionary<string, Quaternion>();
            foreach (SkeletonBone bone in avatar.humanDescription.skeleton) rotations[bone.name] = bone.rotation;
            return rotations;
        }

        /// <summary>
        /// The bone's T-pose rotation relative to the character: the T-pose local rotations from
        /// the character's root down to the bone (a transform the avatar does not list keeps its
        /// own local rotation).
        /// </summary>
        Quaternion RestRotation(Transform bone, Dictionary<string, Quaternion> tPose)
        {
            Quaternion rest = Quaternion.identity;
            for (Transform node = bone; node != null && node != transform; node = node.parent)
                rest = (tPose.TryGetValue(node.name, out Quaternion local) ? local : node.localRotation) * rest;
            return rest;
        }

        void LateUpdate()
        {
            ClientSession session = Client != null ? Client.Session : null;
            if (session == null || bones.Count == 0 || !session.HasPose) return;
            session.Skeleton.WorldPose(session.Pose, jointPositions, jointRotations);
            Vector3 root = session.Pose.Root.ToVector3();
            hips.position = transform.TransformPoint(new Vector3(root.x, root.y * hipHeightScale, root.z));
            foreach (BoundBone bound in bones)
                bound.Bone.rotation = transform.rotation * jointRotations[bound.Joint].ToQuaternion() * bound.Rest;
        }
    }
}
