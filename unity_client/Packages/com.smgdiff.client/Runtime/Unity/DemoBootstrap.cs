using System.Collections.Generic;
using UnityEngine;
using UnityEngine.InputSystem;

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

        /// <summary>The capsule footballer this built (its Root is the pelvis); null before Awake.</summary>
        public FigureView Figure => figure;
        // What Awake made outside this object, removed with it (a player taken out during play, a test's teardown).
        readonly List<Object> built = new List<Object>();

        /// <summary>
        /// The drop-in player (GameObject > SMGDiff Player, and the PlayMode tests): one object with
        /// the connection, input, HUD and debug drawing, which builds the figure, ball, camera and,
        /// with BuildPitch, the pitch when it wakes. It comes inactive, so the caller can set it up
        /// (server, input, preset) before any of it runs; SetActive(true) starts it.
        /// </summary>
        public static DemoBootstrap CreatePlayer(InputActionAsset actions, ControlFeelAsset feel)
        {
            var player = new GameObject("SMGDiff Player");
            player.SetActive(false);
            var bootstrap = player.AddComponent<DemoBootstrap>();
            player.GetComponent<ControlInputReader>().Actions = actions;
            player.GetComponent<SessionClient>().Feel = feel;
            return bootstrap;
        }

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
            var ball = new GameObject("Ball").AddComponent<BallView>();
            ball.Client = client;
            built.Add(figure.gameObject);
            built.Add(ball.gameObject);
            if (HumanoidCharacter != null)
            {
                GameObject character = Instantiate(HumanoidCharacter);
                character.AddComponent<HumanoidRetarget>().Client = client;
                figure.ShowCapsules = false;
                built.Add(character);
            }

            followCamera = MakeCamera().AddComponent<FollowCamera>();
            built.Add(followCamera);
            followCamera.Controls = GetComponent<ControlInputReader>();
            client.CameraTransform = followCamera.transform;

            var drawing = GetComponent<DebugDrawing>();
            drawing.Client = client;
            var hud = GetComponent<SessionHud>();
            hud.Client = client;
            hud.Drawing = drawing;
        }

        void OnDestroy()
        {
            foreach (Object made in built)
            {
                if (made != null) Destroy(made);
            }
        }

        // The figure's pelvis exists only once the server's welcome has described the skeleton.
        void Update()
        {
            if (followCamera.Target == null) followCamera.Target = figure.Root;
        }

        void AddSun()
        {
            var sun = new GameObject("Sun").AddComponent<Light>();
            built.Add(sun.gameObject);
            sun.type = LightType.Directional;
            sun.shadows = LightShadows.Soft;
            sun.intensity = 1.1f;
            sun.transform.rotation = Quaternion.Euler(50f, -30f, 0f);
        }

        // The scene's main camera gets a FollowCamera (removed with the player); without one, a camera is made.
        GameObject MakeCamera()
        {
            Camera existing = Camera.main;
            if (existing != null) return existing.gameObject;
            var camera = new GameObject("Follow Camera") { tag = "MainCamera" }.AddComponent<Camera>();
            built.Add(camera.gameObject);
            camera.nearClipPlane = 0.05f;
            camera.farClipPlane = 400f;
            camera.fieldOfView = 55f;
            return camera.gameObject;
        }
    }
}
