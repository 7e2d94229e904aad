using UnityEngine;

namespace SMGDiff.Unity
{
    /// <summary>
    /// A camera that trails the footballer and orbits with the right stick or a right-button
    /// mouse drag. It never turns by itself: control directions are relative to the camera, and
    /// a camera that followed the player's facing would turn the input under the player's thumb.
    /// </summary>
    [DefaultExecutionOrder(100)]
    public sealed class FollowCamera : MonoBehaviour
    {
        public Transform Target;
        public ControlInputReader Controls;

        public float Distance = 6.5f;
        public float Height = 2.6f;
        [Tooltip("Height above the ground the camera looks at, metres.")]
        public float LookHeight = 0.9f;
        [Tooltip("Seconds for the camera to cover half the way to the footballer: higher is calmer.")]
        public float FollowHalflife = 0.12f;
        public float StickDegreesPerSecond = 140f;
        public float MouseDegreesPerPixel = 0.25f;

        /// <summary>Degrees about +Y; 0 looks along +Z, the way the footballer faces at the start.</summary>
        public float Yaw;

        Vector3 focus;

        void LateUpdate()
        {
            if (Controls != null) Yaw += Controls.OrbitStick.x * StickDegreesPerSecond * Time.deltaTime + Controls.OrbitMouse.x * MouseDegreesPerPixel;
            if (Target != null)
            {
                Vector3 wanted = new Vector3(Target.position.x, LookHeight, Target.position.z);
                float blend = FollowHalflife > 0f ? 1f - Mathf.Pow(2f, -Time.deltaTime / FollowHalflife) : 1f;
                focus = Vector3.Lerp(focus, wanted, blend);
            }
            Quaternion heading = Quaternion.Euler(0f, Yaw, 0f);
            transform.position = focus - heading * Vector3.forward * Distance + Vector3.up * (Height - LookHeight);
            transform.LookAt(focus);
        }
    }
}
