// COMPILE-ONLY STUB of the part of the UnityEngine API that SMGDiff's MonoBehaviours use
// (Unity 6000.3). Nothing here runs: every member throws. It exists so that CI can compile
// Runtime/Unity and Editor with mcs and catch a renamed member, a typo or a wrong signature
// without Unity. Signatures follow Unity's scripting reference; add a member only when the glue
// starts to use it, with the signature the reference gives.
using System;
using System.Collections;

namespace UnityEngine
{
    public class Object
    {
        public string name { get => throw null; set => throw null; }
        public static void Destroy(Object obj) => throw null;
        public static void Destroy(Object obj, float t) => throw null;
        public static T Instantiate<T>(T original) where T : Object => throw null;
        public static bool operator ==(Object x, Object y) => throw null;
        public static bool operator !=(Object x, Object y) => throw null;
        public static implicit operator bool(Object exists) => throw null;
        public override bool Equals(object other) => throw null;
        public override int GetHashCode() => throw null;
    }

    public class Component : Object
    {
        public Transform transform => throw null;
        public GameObject gameObject => throw null;
        public string tag { get => throw null; set => throw null; }
        public T GetComponent<T>() => throw null;
    }

    public class Behaviour : Component
    {
        public bool enabled { get => throw null; set => throw null; }
        public bool isActiveAndEnabled => throw null;
    }

    public class MonoBehaviour : Behaviour { }

    public class ScriptableObject : Object
    {
        public static T CreateInstance<T>() where T : ScriptableObject => throw null;
    }

    public sealed class GameObject : Object
    {
        public GameObject() => throw null;
        public GameObject(string name) => throw null;
        public GameObject(string name, params Type[] components) => throw null;
        public Transform transform => throw null;
        public bool activeSelf => throw null;
        public string tag { get => throw null; set => throw null; }
        public void SetActive(bool value) => throw null;
        public T AddComponent<T>() where T : Component => throw null;
        public T GetComponent<T>() => throw null;
        public static GameObject CreatePrimitive(PrimitiveType type) => throw null;
    }

    public class Transform : Component, IEnumerable
    {
        public Vector3 position { get => throw null; set => throw null; }
        public Vector3 localPosition { get => throw null; set => throw null; }
        public Quaternion rotation { get => throw null; set => throw null; }
        public Quaternion localRotation { get => throw null; set => throw null; }
        public Vector3 localScale { get => throw null; set => throw null; }
        public Vector3 eulerAngles { get => throw null; set => throw null; }
        public Transform parent { get => throw null; set => throw null; }
        public void SetParent(Transform p) => throw null;
        public void SetParent(Transform parent, bool worldPositionStays) => throw null;
        public Vector3 TransformPoint(Vector3 position) => throw null;
        public void LookAt(Transform target) => throw null;
        public void LookAt(Vector3 worldPosition) => throw null;
        public IEnumerator GetEnumerator() => throw null;
    }

    public struct Vector2
    {
        public float x, y;
        public Vector2(float x, float y) => throw null;
        public static Vector2 zero => throw null;
        public static Vector2 operator *(Vector2 a, float d) => throw null;
        public static Vector2 operator *(float d, Vector2 a) => throw null;
        public static Vector2 operator +(Vector2 a, Vector2 b) => throw null;
    }

    public struct Vector3
    {
        public float x, y, z;
        public Vector3(float x, float y, float z) => throw null;
        public static Vector3 zero => throw null;
        public static Vector3 one => throw null;
        public static Vector3 up => throw null;
        public static Vector3 forward => throw null;
        public Vector3 normalized => throw null;
        public float magnitude => throw null;
        public static Vector3 Lerp(Vector3 a, Vector3 b, float t) => throw null;
        public static Vector3 operator +(Vector3 a, Vector3 b) => throw null;
        public static Vector3 operator -(Vector3 a, Vector3 b) => throw null;
        public static Vector3 operator -(Vector3 a) => throw null;
        public static Vector3 operator *(Vector3 a, float d) => throw null;
        public static Vector3 operator *(float d, Vector3 a) => throw null;
    }

    public struct Quaternion
    {
        public float x, y, z, w;
        public Quaternion(float x, float y, float z, float w) => throw null;
        public static Quaternion identity => throw null;
        public static Quaternion Euler(float x, float y, float z) => throw null;
        public static Quaternion FromToRotation(Vector3 fromDirection, Vector3 toDirection) => throw null;
        public static Quaternion Inverse(Quaternion rotation) => throw null;
        public static Quaternion operator *(Quaternion lhs, Quaternion rhs) => throw null;
        public static Vector3 operator *(Quaternion rotation, Vector3 point) => throw null;
    }

    public struct Color
    {
        public float r, g, b, a;
        public Color(float r, float g, float b) => throw null;
        public Color(float r, float g, float b, float a) => throw null;
        public static Color white => throw null;
        public static Color Lerp(Color a, Color b, float t) => throw null;
    }

    public struct Rect
    {
        public Rect(float x, float y, float width, float height) => throw null;
    }

    public struct Mathf
    {
        public const float PI = 3.14159274f;
        public const float Rad2Deg = 57.29578f;
        public static float Sin(float f) => throw null;
        public static float Cos(float f) => throw null;
        public static float Pow(float f, float p) => throw null;
        public static float Min(float a, float b) => throw null;
        public static int Min(int a, int b) => throw null;
    }

    public class Time
    {
        public static float deltaTime => throw null;
        public static int frameCount => throw null;
    }

    public class Application
    {
        public static bool isPlaying => throw null;
        public static bool isEditor => throw null;
        public static bool isBatchMode => throw null;
        public static bool runInBackground { get => throw null; set => throw null; }
        public static string version => throw null;
        public static string unityVersion => throw null;
        public static string dataPath => throw null;
        public static string persistentDataPath => throw null;
    }

    public enum LogType { Error = 0, Assert = 1, Warning = 2, Log = 3, Exception = 4 }

    public abstract class CustomYieldInstruction : IEnumerator
    {
        public abstract bool keepWaiting { get; }
        public object Current => throw null;
        public bool MoveNext() => throw null;
        public virtual void Reset() => throw null;
    }

    /// <summary>Suspends a coroutine until the predicate is true (evaluated each frame after Update).</summary>
    public sealed class WaitUntil : CustomYieldInstruction
    {
        public WaitUntil(Func<bool> predicate) => throw null;
        public override bool keepWaiting => throw null;
    }

    public class Debug
    {
        public static void Log(object message) => throw null;
        public static void Log(object message, Object context) => throw null;
        public static void LogWarning(object message) => throw null;
        public static void LogWarning(object message, Object context) => throw null;
        public static void LogError(object message) => throw null;
        public static void LogError(object message, Object context) => throw null;
    }

    public enum KeyCode
    {
        Backspace = 8, Space = 32,
        A = 97, B = 98, C = 99, D = 100, E = 101, Q = 113, S = 115, W = 119,
        UpArrow = 273, DownArrow = 274, RightArrow = 275, LeftArrow = 276,
        F1 = 282, F9 = 290, RightShift = 303, LeftShift = 304,
    }

    /// <summary>The old Input Manager (the glue's fallback without ENABLE_INPUT_SYSTEM).</summary>
    public class Input
    {
        public static bool GetKey(KeyCode key) => throw null;
        public static bool GetKeyDown(KeyCode key) => throw null;
        public static bool GetMouseButton(int button) => throw null;
        public static float GetAxis(string axisName) => throw null;
    }

    public sealed class Camera : Behaviour
    {
        public static Camera main => throw null;
        public float nearClipPlane { get => throw null; set => throw null; }
        public float farClipPlane { get => throw null; set => throw null; }
        public float fieldOfView { get => throw null; set => throw null; }
    }

    public enum LightType { Spot = 0, Directional = 1, Point = 2 }
    public enum LightShadows { None = 0, Hard = 1, Soft = 2 }

    public sealed class Light : Behaviour
    {
        public LightType type { get => throw null; set => throw null; }
        public LightShadows shadows { get => throw null; set => throw null; }
        public float intensity { get => throw null; set => throw null; }
    }

    public sealed class Shader : Object
    {
        public static Shader Find(string name) => throw null;
    }

    public class Material : Object
    {
        public Material(Shader shader) => throw null;
        public Material(Material source) => throw null;
        public Color color { get => throw null; set => throw null; }
    }

    public class Renderer : Component
    {
        public bool enabled { get => throw null; set => throw null; }
        public Material material { get => throw null; set => throw null; }
        public Material sharedMaterial { get => throw null; set => throw null; }
        public Rendering.ShadowCastingMode shadowCastingMode { get => throw null; set => throw null; }
        public bool receiveShadows { get => throw null; set => throw null; }
    }

    public class MeshRenderer : Renderer { }

    public sealed class LineRenderer : Renderer
    {
        public bool loop { get => throw null; set => throw null; }
        public Color startColor { get => throw null; set => throw null; }
        public Color endColor { get => throw null; set => throw null; }
        public float widthMultiplier { get => throw null; set => throw null; }
        public bool useWorldSpace { get => throw null; set => throw null; }
        public int positionCount { get => throw null; set => throw null; }
        public void SetPositions(Vector3[] positions) => throw null;
    }

    public class Collider : Component { }

    public enum PrimitiveType { Sphere = 0, Capsule = 1, Cylinder = 2, Cube = 3, Plane = 4, Quad = 5 }

    public enum HumanBodyBones
    {
        Hips = 0, LeftUpperLeg = 1, RightUpperLeg = 2, LeftLowerLeg = 3, RightLowerLeg = 4, LeftFoot = 5,
        RightFoot = 6, Spine = 7, Chest = 8, Neck = 9, Head = 10, LeftShoulder = 11, RightShoulder = 12,
        LeftUpperArm = 13, RightUpperArm = 14, LeftLowerArm = 15, RightLowerArm = 16, LeftHand = 17,
        RightHand = 18, LeftToes = 19, RightToes = 20, UpperChest = 54,
    }

    public struct SkeletonBone
    {
        public string name;
        public Vector3 position;
        public Quaternion rotation;
        public Vector3 scale;
    }

    public struct HumanDescription
    {
        public SkeletonBone[] skeleton;
    }

    public class Avatar : Object
    {
        public bool isHuman => throw null;
        public HumanDescription humanDescription => throw null;
    }

    public class Animator : Behaviour
    {
        public bool isHuman => throw null;
        public Avatar avatar { get => throw null; set => throw null; }
        public Transform GetBoneTransform(HumanBodyBones humanBoneId) => throw null;
    }

    // Immediate-mode GUI (the HUD).
    public class GUIStyle { }
    public sealed class GUISkin : ScriptableObject { public GUIStyle box { get => throw null; set => throw null; } }
    public sealed class GUILayoutOption { }

    public class GUIContent
    {
        public GUIContent() => throw null;
        public GUIContent(string text) => throw null;
        public GUIContent(string text, string tooltip) => throw null;
    }

    public class GUI
    {
        public static GUISkin skin { get => throw null; set => throw null; }

        public abstract class Scope : IDisposable
        {
            protected abstract void CloseScope();
            public void Dispose() => throw null;
        }
    }

    public class GUILayout
    {
        public static void BeginArea(Rect screenRect, GUIStyle style) => throw null;
        public static void EndArea() => throw null;
        public static void BeginHorizontal(params GUILayoutOption[] options) => throw null;
        public static void EndHorizontal() => throw null;
        public static void Label(string text, params GUILayoutOption[] options) => throw null;
        public static bool Button(string text, params GUILayoutOption[] options) => throw null;
        public static bool Button(GUIContent content, params GUILayoutOption[] options) => throw null;
    }

    // Attributes on the glue's fields and classes.
    [AttributeUsage(AttributeTargets.Field, Inherited = true, AllowMultiple = false)]
    public abstract class PropertyAttribute : Attribute { }

    [AttributeUsage(AttributeTargets.Field, Inherited = true, AllowMultiple = true)]
    public class HeaderAttribute : PropertyAttribute { public HeaderAttribute(string header) => throw null; }

    [AttributeUsage(AttributeTargets.Field, Inherited = true, AllowMultiple = false)]
    public class TooltipAttribute : PropertyAttribute { public TooltipAttribute(string tooltip) => throw null; }

    [AttributeUsage(AttributeTargets.Field, Inherited = true, AllowMultiple = false)]
    public sealed class RangeAttribute : PropertyAttribute { public RangeAttribute(float min, float max) => throw null; }

    [AttributeUsage(AttributeTargets.Field)]
    public sealed class SerializeField : Attribute { }

    [AttributeUsage(AttributeTargets.Class, AllowMultiple = true, Inherited = true)]
    public sealed class RequireComponent : Attribute
    {
        public RequireComponent(Type requiredComponent) => throw null;
        public RequireComponent(Type requiredComponent, Type requiredComponent2) => throw null;
        public RequireComponent(Type requiredComponent, Type requiredComponent2, Type requiredComponent3) => throw null;
    }

    [AttributeUsage(AttributeTargets.Class)]
    public class DefaultExecutionOrder : Attribute { public DefaultExecutionOrder(int order) => throw null; }

    [AttributeUsage(AttributeTargets.Class, Inherited = false)]
    public sealed class CreateAssetMenuAttribute : Attribute
    {
        public string menuName { get => throw null; set => throw null; }
        public string fileName { get => throw null; set => throw null; }
        public int order { get => throw null; set => throw null; }
    }
}

namespace UnityEngine.Rendering
{
    public enum ShadowCastingMode { Off = 0, On = 1, TwoSided = 2, ShadowsOnly = 3 }
}

namespace UnityEngine.SceneManagement
{
    public struct Scene
    {
        public string path => throw null;
        public bool isDirty => throw null;
    }

    public class SceneManager
    {
        public static Scene GetActiveScene() => throw null;
    }
}
