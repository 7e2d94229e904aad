using UnityEngine;

namespace SMGDiff.Unity
{
    /// <summary>The ball: a sphere of the server's ball radius at the pose's ball centre.</summary>
    public sealed class BallView : MonoBehaviour
    {
        public SessionClient Client;
        public Color Color = new Color(0.97f, 0.97f, 0.92f);

        GameObject ball;

        void Start()
        {
            ball = MaterialPalette.Primitive(PrimitiveType.Sphere, "Ball", transform, Color);
            ball.SetActive(false);
        }

        void LateUpdate()
        {
            var session = Client != null ? Client.Session : null;
            if (session == null || ball == null) return;  // scripts reloaded in Play mode: SessionClient stops play
            bool visible = session.HasPose;
            if (ball.activeSelf != visible) ball.SetActive(visible);
            if (!visible) return;
            ball.transform.localScale = Vector3.one * (float)(2.0 * session.Welcome.BallRadius);
            ball.transform.position = session.Pose.Ball.ToVector3();
        }
    }
}
