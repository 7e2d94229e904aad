// COMPILE-ONLY STUB of the part of the UnityEditor API that SMGDiff's editor code and the
// runtime's `#if UNITY_EDITOR` lines use (Unity 6000.3). Nothing here runs: every member throws.
// Signatures follow Unity's scripting reference.
using System;
using UnityEngine;
using Object = UnityEngine.Object;

namespace UnityEditor
{
    public class Editor : ScriptableObject
    {
        public Object target { get => throw null; set => throw null; }
        public SerializedObject serializedObject => throw null;
        public virtual void OnInspectorGUI() => throw null;
    }

    [AttributeUsage(AttributeTargets.Class, AllowMultiple = false, Inherited = true)]
    public class CustomEditor : Attribute { public CustomEditor(Type inspectedType) => throw null; }

    [AttributeUsage(AttributeTargets.Class)]
    public class InitializeOnLoadAttribute : Attribute { }

    [AttributeUsage(AttributeTargets.Method, AllowMultiple = true)]
    public sealed class MenuItem : Attribute
    {
        public string menuItem;
        public bool validate;
        public int priority;
        public MenuItem(string itemName) => throw null;
        public MenuItem(string itemName, bool isValidateFunction) => throw null;
        public MenuItem(string itemName, bool isValidateFunction, int priority) => throw null;
    }

    public class SerializedObject : IDisposable
    {
        public void Update() => throw null;
        public SerializedProperty FindProperty(string propertyPath) => throw null;
        public bool ApplyModifiedProperties() => throw null;
        public void Dispose() => throw null;
    }

    public enum SerializedPropertyType { Generic = -1, Integer = 0, Boolean = 1, Float = 2, String = 3 }

    public class SerializedProperty
    {
        public string name => throw null;
        public SerializedPropertyType propertyType => throw null;
        public int arraySize { get => throw null; set => throw null; }
        public int intValue { get => throw null; set => throw null; }
        public double doubleValue { get => throw null; set => throw null; }
        public string stringValue { get => throw null; set => throw null; }
        public SerializedProperty FindPropertyRelative(string relativePropertyPath) => throw null;
        public SerializedProperty GetArrayElementAtIndex(int index) => throw null;
    }

    public enum MessageType { None = 0, Info = 1, Warning = 2, Error = 3 }

    public sealed class EditorStyles
    {
        public static GUIStyle boldLabel => throw null;
    }

    public class EditorGUI
    {
        public static void BeginChangeCheck() => throw null;
        public static bool EndChangeCheck() => throw null;
    }

    public class EditorGUILayout
    {
        public static void HelpBox(string message, MessageType type) => throw null;
        public static void LabelField(string label, GUIStyle style, params GUILayoutOption[] options) => throw null;
        public static void LabelField(GUIContent label, GUIContent label2, params GUILayoutOption[] options) => throw null;
        public static void Space() => throw null;
        public static void MinMaxSlider(GUIContent label, ref float minValue, ref float maxValue, float minLimit, float maxLimit, params GUILayoutOption[] options) => throw null;
        public static int Popup(GUIContent label, int selectedIndex, GUIContent[] displayedOptions, params GUILayoutOption[] options) => throw null;
        public static int IntSlider(GUIContent label, int value, int leftValue, int rightValue, params GUILayoutOption[] options) => throw null;
        public static float Slider(GUIContent label, float value, float leftValue, float rightValue, params GUILayoutOption[] options) => throw null;

        public class HorizontalScope : GUI.Scope
        {
            public HorizontalScope(params GUILayoutOption[] options) => throw null;
            protected override void CloseScope() => throw null;
        }
    }

    public sealed class ObjectNames
    {
        public static string NicifyVariableName(string name) => throw null;
    }

    public class Undo
    {
        public static void RecordObject(Object objectToUndo, string name) => throw null;
        public static void RegisterCreatedObjectUndo(Object objectToUndo, string name) => throw null;
    }

    public class EditorUtility
    {
        public static void SetDirty(Object target) => throw null;
        public static string SaveFilePanelInProject(string title, string defaultName, string extension, string message) => throw null;
        public static void RevealInFinder(string path) => throw null;
    }

    public class AssetDatabase
    {
        public static void CreateAsset(Object asset, string path) => throw null;
        public static void SaveAssets() => throw null;
        public static T LoadAssetAtPath<T>(string assetPath) where T : Object => throw null;
        public static string GUIDToAssetPath(string guid) => throw null;
    }

    public class EditorGUIUtility
    {
        public static void PingObject(Object obj) => throw null;
    }

    public class Selection
    {
        public static Object activeObject { get => throw null; set => throw null; }
    }

    public sealed class EditorApplication
    {
        public delegate void CallbackFunction();
        public static CallbackFunction delayCall;
        public static bool isPlaying { get => throw null; set => throw null; }
        public static bool isPlayingOrWillChangePlaymode => throw null;
    }

    public sealed class SessionState
    {
        public static bool GetBool(string key, bool defaultValue) => throw null;
        public static void SetBool(string key, bool value) => throw null;
    }

    public static class AssemblyReloadEvents
    {
        public delegate void AssemblyReloadCallback();
        public static event AssemblyReloadCallback beforeAssemblyReload { add => throw null; remove => throw null; }
    }
}

namespace UnityEditor.SceneManagement
{
    using UnityEngine.SceneManagement;

    public enum OpenSceneMode { Single = 0, Additive = 1, AdditiveWithoutLoading = 2 }

    public sealed class EditorSceneManager
    {
        public static Scene OpenScene(string scenePath, OpenSceneMode mode = OpenSceneMode.Single) => throw null;
        public static bool SaveCurrentModifiedScenesIfUserWantsTo() => throw null;
    }
}
