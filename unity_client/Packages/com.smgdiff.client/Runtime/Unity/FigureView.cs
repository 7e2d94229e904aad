using SMGDiff.Core.Geometry;
using SMGDiff.Core.Playback;
using SMGDiff.Core.Session;
using UnityEngine;

namespace SMGDiff.Unity
{
    /// <summary>
    /// The footballer as capsules, one per bone, built from the skeleton the server describes in
    /// `welcome` (no character mesh needed), posed from the session's pose every frame. Joints are
    /// a transform hierarchy like any rig: each joint sits at its rest offset under its parent and
    /// takes the frame's local rotation. Left limbs are a lighter shade, so a mirrored pose shows.
    /// </summary>
    public sealed class FigureView : MonoBehaviour
    {
        public SessionClient Client;

        [Tooltip("Show the capsules (switch off when a Humanoid character shows the motion instead).")]
        public bool ShowCapsules = true;

        public Color Shirt = new Color(0.10f, 0.30f, 0.80f);
        public Color Shorts = new Color(0.95f, 0.95f, 0.95f);
        public Color Skin = new Color(0.90f, 0.72f, 0.58f);
        public Color Boots = new Color(0.08f, 0.08f, 0.08f);

        Transform[] joints;
        GameObject capsules;

        /// <summary>The pelvis, for a camera to follow; null before the first session.</summary>
        public Transform Root => joints != null ? joints[0] : null;

        void Start()
        {
            if (Client != null && Client.Session != null) Client.Session.SessionStarted += Build;
        }

        void OnDestroy()
        {
            if (Client != null && Client.Session != null) Client.Session.SessionStarted -= Build;
        }

        void Build(ClientSession session)
        {
            if (capsules != null) Destroy(capsules);
            Skeleton skeleton = session.Skeleton;
            capsules = new GameObject("Joints");
            capsules.transform.SetParent(transform, false);
            joints = new Transform[skeleton.JointCount];
            for (int joint = 0; joint < joints.Length; joint++)
            {
                joints[joint] = new GameObject(skeleton.JointNames[joint]).transform;
                Transform parent = joint == 0 ? capsules.transform : joints[skeleton.Parents[joint]];
                joints[joint].SetParent(parent, false);
                joints[joint].localPosition = skeleton.RestOffsets[joint].ToVector3();
                if (joint > 0) AddBone(parent, skeleton.RestOffsets[joint].ToVector3(), skeleton.JointNames[joint]);
            }
            int head = skeleton.IndexOf("head");
            if (head >= 0) AddHead(joints[head]);
        }

        /// <summary>A capsule from a joint's parent to the joint, a child of the parent so it turns with it.</summary>
        void AddBone(Transform parent, Vector3 offset, string childName)
        {
            float radius = BoneRadius(childName);
            GameObject bone = MaterialPalette.Primitive(PrimitiveType.Capsule, "bone to " + childName, parent, BoneColor(childName));
            // Unity's capsule is 2 m tall and 1 m wide along Y; it overlaps each joint by half a radius.
            bone.transform.localPosition = offset * 0.5f;
            bone.transform.localRotation = Quaternion.FromToRotation(Vector3.up, offset.normalized);
            bone.transform.localScale = new Vector3(radius * 2f, (offset.magnitude + radius) * 0.5f, radius * 2f);
        }

        void AddHead(Transform head)
        {
            GameObject skull = MaterialPalette.Primitive(PrimitiveType.Sphere, "skull", head, Skin);
            skull.transform.localPosition = new Vector3(0f, 0.09f, 0.01f);
            skull.transform.localScale = Vector3.one * 0.21f;
            // A nose shows which way the head faces.
            GameObject nose = MaterialPalette.Primitive(PrimitiveType.Sphere, "nose", head, Boots);
            nose.transform.localPosition = new Vector3(0f, 0.09f, 0.11f);
            nose.transform.localScale = Vector3.one * 0.04f;
        }

        static float BoneRadius(string childName)
        {
            if (childName.Contains("spine") || childName == "neck") return 0.11f;
            if (childName.Contains("hip")) return 0.09f;
            if (childName.Contains("knee")) return 0.07f;
            if (childName.Contains("ankle")) return 0.055f;
            if (childName.Contains("foot")) return 0.045f;
            if (childName.Contains("elbow") || childName.Contains("shoulder")) return 0.05f;
            if (childName == "head") return 0.05f;
            if (childName.Contains("collar")) return 0.06f;
            return 0.04f;
        }

        Color BoneColor(string childName)
        {
            Color color;
            if (childName.Contains("foot")) color = Boots;
            else if (childName.Contains("knee") || childName.Contains("hip")) color = Shorts;
            else if (childName.Contains("ankle")) color = Shirt;  // socks in the shirt's colour
            else if (childName.Contains("wrist") || childName.Contains("hand") || childName == "head") color = Skin;
            else color = Shirt;
            return childName.StartsWith("l_") ? Color.Lerp(color, Color.white, 0.3f) : color;
        }

        void LateUpdate()
        {
            ClientSession session = Client != null ? Client.Session : null;
            if (joints == null || session == null) return;  // before the first welcome, or scripts reloaded in Play mode
            bool visible = ShowCapsules && session.HasPose;
            if (capsules.activeSelf != visible) capsules.SetActive(visible);
            if (!session.HasPose) return;
            PoseFrame pose = session.Pose;
            joints[0].localPosition = pose.Root.ToVector3();
            for (int joint = 0; joint < joints.Length; joint++) joints[joint].localRotation = pose.Rotations[joint].ToQuaternion();
        }
    }
}
