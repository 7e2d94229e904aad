using SMGDiff.Core.Control;
using SMGDiff.Core.Geometry;
using UnityEngine;
using UnityEngine.InputSystem;

namespace SMGDiff.Unity
{
    /// <summary>
    /// Reads the devices into a DeviceState each frame; what the state means (intensity, skill)
    /// is ControlMapper's business. Reads the Input System actions of SMGDiffControls.inputactions
    /// (Keyboard&amp;Mouse and Gamepad schemes). A project still on the old Input Manager (the
    /// Input System's backends switched off) falls back to keyboard and mouse through
    /// UnityEngine.Input, so the demo plays either way.
    /// A skill button is the action named as its skill (Shoot for "shoot": the Input System finds
    /// actions by name whatever the case), so a skill the server adds to its table needs an action
    /// in the asset and no code.
    /// The actions field is declared on both paths: the Input System package is a dependency of
    /// this assembly either way, and a field that exists only under ENABLE_INPUT_SYSTEM would be
    /// dropped from the scene when it is saved with the backends off, losing the input for good.
    /// </summary>
    public sealed class ControlInputReader : MonoBehaviour
    {
        [Tooltip("The actions asset with the Player map (Packages/com.smgdiff.client/Runtime/Input/SMGDiffControls.inputactions).")]
        public InputActionAsset Actions;

        /// <summary>
        /// Input from code instead of the devices (a PlayMode test, a bot, a scripted demo): while
        /// set, Read returns this state as it is, its camera yaw included; null (the default) reads
        /// the devices. A property, so a scene never saves it.
        /// </summary>
        public DeviceState? Scripted { get; set; }

        /// <param name="skills">The session's skills (ClientSession.Skills): which buttons to read; null reads none.</param>
        public DeviceState Read(float cameraYawDegrees, SkillTable skills) => Scripted ?? ReadDevices(cameraYawDegrees, skills);

#if ENABLE_INPUT_SYSTEM
        InputAction moveKeys, moveStick, sprint, offBall, newBall, lookStick, lookMouse, resetButton, toggleDebug, record;
        InputActionMap player;

        void OnEnable()
        {
            if (Actions == null)
            {
                Debug.LogError("ControlInputReader needs the SMGDiffControls input actions asset: no input is read.", this);
                return;
            }
            InputActionMap map = player = Actions.FindActionMap("Player", true);
            moveKeys = map.FindAction("MoveKeys", true);
            moveStick = map.FindAction("MoveStick", true);
            sprint = map.FindAction("Sprint", true);
            offBall = map.FindAction("OffBall", true);
            newBall = map.FindAction("NewBall", true);
            lookStick = map.FindAction("LookStick", true);
            lookMouse = map.FindAction("LookMouse", true);
            resetButton = map.FindAction("Reset", true);
            toggleDebug = map.FindAction("ToggleDebug", true);
            record = map.FindAction("Record", true);
            map.Enable();
        }

        void OnDisable()
        {
            if (Actions != null) Actions.FindActionMap("Player", true).Disable();
        }

        bool Ready => moveKeys != null;

        DeviceState ReadDevices(float cameraYawDegrees, SkillTable skills)
        {
            if (!Ready) return new DeviceState { CameraYawDegrees = cameraYawDegrees };
            float sprintValue = sprint.ReadValue<float>();
            var state = new DeviceState
            {
                Keys = ToVec2(moveKeys.ReadValue<Vector2>()),
                SprintKey = sprintValue >= 0.5f,
                Stick = ToVec2(moveStick.ReadValue<Vector2>()),
                SprintTrigger = sprintValue,
                OffBallToggle = offBall.IsPressed(),
                NewBall = newBall.IsPressed(),
                CameraYawDegrees = cameraYawDegrees,
            };
            if (skills == null) return state;
            foreach (SkillSpec skill in skills.Tapped)
            {
                InputAction button = player.FindAction(skill.Name, false);
                if (button != null && button.IsPressed()) state.HoldSkill(skill.Index);
            }
            return state;
        }

        /// <summary>Right stick, -1 .. 1: a turning rate.</summary>
        public Vector2 OrbitStick => Ready ? lookStick.ReadValue<Vector2>() : Vector2.zero;

        /// <summary>Mouse movement this frame in pixels while the right button is held.</summary>
        public Vector2 OrbitMouse => Ready ? lookMouse.ReadValue<Vector2>() : Vector2.zero;

        public bool ResetPressed => Ready && resetButton.WasPressedThisFrame();
        public bool ToggleDebugPressed => Ready && toggleDebug.WasPressedThisFrame();
        public bool RecordPressed => Ready && record.WasPressedThisFrame();

        static Vec2 ToVec2(Vector2 v) => new Vec2(v.x, v.y);
#else
        // The Input Manager has no named actions: the keys of the skills this fallback knows.
        static readonly System.Collections.Generic.Dictionary<string, KeyCode> LegacySkillKeys =
            new System.Collections.Generic.Dictionary<string, KeyCode> { { "shoot", KeyCode.Space }, { "trick", KeyCode.E }, { "celebrate", KeyCode.C } };

        DeviceState ReadDevices(float cameraYawDegrees, SkillTable skills)
        {
            float x = Axis(KeyCode.D, KeyCode.RightArrow) - Axis(KeyCode.A, KeyCode.LeftArrow);
            float y = Axis(KeyCode.W, KeyCode.UpArrow) - Axis(KeyCode.S, KeyCode.DownArrow);
            var state = new DeviceState
            {
                Keys = new Vec2(x, y),
                SprintKey = Input.GetKey(KeyCode.LeftShift) || Input.GetKey(KeyCode.RightShift),
                OffBallToggle = Input.GetKey(KeyCode.Q),
                NewBall = Input.GetKey(KeyCode.B),
                CameraYawDegrees = cameraYawDegrees,
            };
            if (skills == null) return state;
            foreach (SkillSpec skill in skills.Tapped)
                if (LegacySkillKeys.TryGetValue(skill.Name, out KeyCode key) && Input.GetKey(key)) state.HoldSkill(skill.Index);
            return state;
        }

        public Vector2 OrbitStick => Vector2.zero;

        // The Input Manager's default "Mouse X"/"Mouse Y" axes are scaled deltas; x10 brings them near pixels.
        public Vector2 OrbitMouse => Input.GetMouseButton(1) ? new Vector2(Input.GetAxis("Mouse X"), Input.GetAxis("Mouse Y")) * 10f : Vector2.zero;

        public bool ResetPressed => Input.GetKeyDown(KeyCode.Backspace);
        public bool ToggleDebugPressed => Input.GetKeyDown(KeyCode.F1);
        public bool RecordPressed => Input.GetKeyDown(KeyCode.F9);

        static float Axis(KeyCode key, KeyCode alternative) => Input.GetKey(key) || Input.GetKey(alternative) ? 1f : 0f;
#endif
    }
}
