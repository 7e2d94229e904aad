using SMGDiff.Core.Geometry;
using SMGDiff.Core.Playback;
using SMGDiff.Core.Session;
using UnityEngine;

namespace SMGDiff.Unity
{
    /// <summary>
    /// What the model is doing, drawn in the Game and Scene views: the newest generation's
    /// wished, predicted and blended trajectories, foot contacts, and the ball control weight.
    /// Toggle it all with F1 (gamepad d-pad up) or the HUD, each part in the inspector.
    /// </summary>
    public sealed class DebugDrawing : MonoBehaviour
    {
        public SessionClient Client;

        public bool Visible = true;
        [Tooltip("Yellow: the path the input asks for. Cyan: the trajectory model's path. Magenta: the two blended (HFTE), which the motion follows.")]
        public bool Trajectories = true;
        [Tooltip("Green discs: a foot on the ground. Orange: a foot on the ball. Size is the contact weight.")]
        public bool Contacts = true;
        [Tooltip("A ring under the ball, as wide as the ball control weight w_b: none when the ball flies or rolls freely.")]
        public bool BallControl = true;

        public Color WishedColor = new Color(1f, 0.85f, 0.1f);
        public Color PredictedColor = new Color(0.1f, 0.9f, 1f);
        public Color BlendedColor = new Color(1f, 0.2f, 0.9f);
        public Color GroundContactColor = new Color(0.2f, 1f, 0.3f);
        public Color BallContactColor = new Color(1f, 0.5f, 0.05f);

        const int RingPoints = 32;
        const float LineLift = 0.02f;

        LineRenderer wished, predicted, blended, ring;
        Transform[] contactMarkers;
        int[] contactJoints;
        Vec3[] jointPositions;
        Quat[] jointRotations;
        readonly Vector3[] pathPoints = new Vector3[64];
        readonly Vector3[] ringPoints = new Vector3[RingPoints];

        void Start()
        {
            Shader lineShader = Shader.Find("Sprites/Default");
            wished = Line("wished trajectory", lineShader, WishedColor, 0.04f);
            predicted = Line("predicted trajectory", lineShader, PredictedColor, 0.03f);
            blended = Line("blended trajectory", lineShader, BlendedColor, 0.05f);
            ring = Line("ball control", lineShader, BallContactColor, 0.02f);
            ring.loop = true;
            if (Client != null && Client.Session != null) Client.Session.SessionStarted += Bind;
        }

        void OnDestroy()
        {
            if (Client != null && Client.Session != null) Client.Session.SessionStarted -= Bind;
        }

        LineRenderer Line(string name, Shader shader, Color color, float width)
        {
            var line = new GameObject(name).AddComponent<LineRenderer>();
            line.transform.SetParent(transform, false);
            if (shader != null) line.material = new Material(shader);
            line.startColor = line.endColor = color;
            line.widthMultiplier = width;
            line.useWorldSpace = true;
            line.shadowCastingMode = UnityEngine.Rendering.ShadowCastingMode.Off;
            line.receiveShadows = false;
            line.positionCount = 0;
            return line;
        }

        void Bind(ClientSession session)
        {
            if (contactMarkers != null) foreach (Transform marker in contactMarkers) Destroy(marker.gameObject);
            int channels = PoseFrame.ContactCount;
            contactMarkers = new Transform[channels];
            contactJoints = new int[channels];
            for (int channel = 0; channel < channels; channel++)
            {
                bool ball = channel >= PoseFrame.LeftFootBall;
                contactJoints[channel] = session.Skeleton.IndexOf(PoseFrame.ContactJointNames[channel]);
                contactMarkers[channel] = MaterialPalette.Primitive(ball ? PrimitiveType.Sphere : PrimitiveType.Cylinder,
                    "contact " + channel, transform, ball ? BallContactColor : GroundContactColor).transform;
            }
            jointPositions = new Vec3[session.Skeleton.JointCount];
            jointRotations = new Quat[session.Skeleton.JointCount];
        }

        void Update()
        {
            if (Client != null && Client.Controls != null && Client.Controls.ToggleDebugPressed) Visible = !Visible;
        }

        void LateUpdate()
        {
            ClientSession session = Client != null ? Client.Session : null;
            if (session == null || wished == null) return;  // scripts reloaded in Play mode: SessionClient stops play
            bool posed = Visible && session.HasPose;
            DrawPath(wished, posed && Trajectories ? session.Wished : null);
            DrawPath(predicted, posed && Trajectories ? session.Predicted : null);
            DrawPath(blended, posed && Trajectories ? session.Blended : null);
            DrawBallControl(posed && BallControl ? session : null);
            DrawContacts(posed && Contacts ? session : null);
        }

        void DrawPath(LineRenderer line, TrajectoryPath path)
        {
            line.enabled = path != null;
            if (path == null) return;
            int count = Mathf.Min(path.Points.Length, pathPoints.Length);
            for (int point = 0; point < count; point++) pathPoints[point] = path.Points[point].ToVector3() + Vector3.up * LineLift;
            line.positionCount = count;
            line.SetPositions(pathPoints);
        }

        void DrawBallControl(ClientSession session)
        {
            float weight = session != null ? session.Pose.BallControl : 0f;
            ring.enabled = weight > 0.01f;
            if (!ring.enabled) return;
            Vector3 centre = session.Pose.Ball.ToVector3();
            float radius = (float)session.Welcome.BallRadius * 1.8f;
            for (int point = 0; point < RingPoints; point++)
            {
                float angle = point * Mathf.PI * 2f / RingPoints;
                ringPoints[point] = new Vector3(centre.x + Mathf.Cos(angle) * radius, LineLift, centre.z + Mathf.Sin(angle) * radius);
            }
            ring.positionCount = RingPoints;
            ring.SetPositions(ringPoints);
            ring.widthMultiplier = 0.05f * weight;
        }

        void DrawContacts(ClientSession session)
        {
            if (contactMarkers == null) return;
            if (session != null) session.Skeleton.WorldPose(session.Pose, jointPositions, jointRotations);
            for (int channel = 0; channel < contactMarkers.Length; channel++)
            {
                int joint = contactJoints[channel];
                float weight = session != null && joint >= 0 ? session.Pose.Contacts[channel] : 0f;
                Transform marker = contactMarkers[channel];
                bool shown = weight > 0.05f;
                if (marker.gameObject.activeSelf != shown) marker.gameObject.SetActive(shown);
                if (!shown) continue;
                Vector3 at = jointPositions[joint].ToVector3();
                if (channel >= PoseFrame.LeftFootBall)
                {
                    marker.position = at;
                    marker.localScale = Vector3.one * 0.1f * weight;
                }
                else
                {
                    marker.position = new Vector3(at.x, 0.005f, at.z);
                    marker.localScale = new Vector3(0.16f * weight, 0.005f, 0.16f * weight);
                }
            }
        }
    }
}
