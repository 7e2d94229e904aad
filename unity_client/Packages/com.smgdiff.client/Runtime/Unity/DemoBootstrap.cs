using UnityEngine;

namespace SMGDiff.Unity
{
    /// <summary>
    /// The demo scene's one object. Its other components (input, session, debug drawing, HUD)
    /// are saved in the scene so their inspectors can be tuned; this builds what needs no
    /// tuning in code: the pitch, a light, the capsule footballer, the ball and the follow camera,
    /// and an optional Humanoid character driven by the same motion.
    /// </summary>
    [RequireComponent(typeof(SessionClient), typeof(DebugDrawing), typeof(SessionHud))]
    public sealed class DemoBootstrap : MonoBehaviour
    {
        [Tooltip("Build the demo's pitch and sun; switch off to play in a scene of your own.")]
        public bool BuildPitch = true;

        [Tooltip("Optional: a Humanoid character prefab (Animator with a Humanoid avatar; its T-pose comes from the avatar) to show the motion on.")]
        public GameObject HumanoidCharacter;

        FigureView figure;
        FollowCamera followCamera;

        void Awake()
        {
            var client = GetComponent<SessionClient>();
            // Keep playing while the editor is behind a terminal (where `make serve` runs).
            Application.runInBackground = true;
            if (BuildPitch)
            {
                PitchBuilder.Build(transform);
                AddSun();
            }

            figure = new GameObject("Footballer").AddComponent<FigureView>();
            figure.Client = client;
            new GameObject("Ball").AddComponent<BallView>().Client = client;
            if (HumanoidCharacter != null)
            {
                GameObject character = Instantiate(HumanoidCharacter);
                character.AddComponent<HumanoidRetarget>().Client = client;
                figure.ShowCapsules = false;
            }

            followCamera = MakeCamera().AddComponent<FollowCamera>();
            followCamera.Controls = GetComponent<ControlInputReader>();
            client.CameraTransform = followCamera.transform;

            var drawing = GetComponent<DebugDrawing>();
            drawing.Client = client;
            var hud = GetComponent<SessionHud>();
            hud.Client = client;
            hud.Drawing = drawing;
        }

        // The figure's pelvis exists only once the server's welcome has described the skeleton.
        void Update()
        {
            if (followCamera.Target == null) followCamera.Target = figure.Root;
        }

        static void AddSun()
        {
            var sun = new GameObject("Sun").AddComponent<Light>();
            sun.type = LightType.Directional;
            sun.shadows = LightShadows.Soft;
            sun.intensity = 1.1f;
            sun.transform.rotation = Quaternion.Euler(50f, -30f, 0f);
        }

        static GameObject MakeCamera()
        {
            Camera existing = Camera.main;
            if (existing != null) return existing.gameObject;
            var camera = new GameObject("Follow Camera") { tag = "MainCamera" }.AddComponent<Camera>();
            camera.nearClipPlane = 0.05f;
            camera.farClipPlane = 400f;
            camera.fieldOfView = 55f;
            return camera.gameObject;
        }
    }
}
