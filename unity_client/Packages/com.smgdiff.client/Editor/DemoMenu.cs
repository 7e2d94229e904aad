using System.IO;
using SMGDiff.Unity;
using UnityEditor;
using UnityEditor.SceneManagement;
using UnityEngine;
using UnityEngine.SceneManagement;

namespace SMGDiff.Editor
{
    /// <summary>
    /// The SMGDiff menu, and a first-time help: the demo project opened on an empty untitled
    /// scene opens the demo scene, so a fresh clone is one Play press from a footballer. In any
    /// other project (the package installed by git URL) Open Demo Scene opens the Demo sample once
    /// Package Manager has imported it, and GameObject > SMGDiff Player puts the same footballer
    /// into the open scene.
    /// </summary>
    [InitializeOnLoad]
    static class DemoMenu
    {
        const string DemoScenePath = "Assets/SMGDiff/Scenes/Demo.unity";   // the demo project's, not the package's
        const string CheckedKey = "SMGDiff.DemoSceneChecked";

        static DemoMenu()
        {
            EditorApplication.delayCall += OpenDemoOnFirstLoad;
        }

        static void OpenDemoOnFirstLoad()
        {
            // Once per editor session, and never over a scene someone is working on.
            // Never in batch mode (CI's -runTests, command-line builds): nobody is there to see a scene.
            if (Application.isBatchMode || SessionState.GetBool(CheckedKey, false) || !File.Exists(DemoScenePath)) return;
            SessionState.SetBool(CheckedKey, true);
            Scene active = SceneManager.GetActiveScene();
            if (!string.IsNullOrEmpty(active.path) || active.isDirty || EditorApplication.isPlayingOrWillChangePlaymode) return;
            EditorSceneManager.OpenScene(DemoScenePath);
        }

        [MenuItem("SMGDiff/Open Demo Scene", priority = 0)]
        static void OpenDemoScene()
        {
            string scene = File.Exists(DemoScenePath) ? DemoScenePath : AssetDatabase.GUIDToAssetPath(PackageAssets.DemoSampleSceneGuid);
            if (string.IsNullOrEmpty(scene) || !File.Exists(scene))
            {
                Debug.LogWarning("SMGDiff: this project has no demo scene yet. Import it with Window > Package Manager > SMGDiff-RT Client > " +
                                 "Samples > Demo > Import, then choose SMGDiff > Open Demo Scene again; or GameObject > SMGDiff Player " +
                                 "puts the footballer into the open scene.");
                return;
            }
            if (EditorSceneManager.SaveCurrentModifiedScenesIfUserWantsTo()) EditorSceneManager.OpenScene(scene);
        }

        /// <summary>The drop-in player (DemoBootstrap.CreatePlayer) with the package's input actions and Default preset.</summary>
        [MenuItem("GameObject/SMGDiff Player", priority = 10)]
        static void CreatePlayer()
        {
            GameObject player = DemoBootstrap.CreatePlayer(AssetDatabase.LoadAssetAtPath<UnityEngine.InputSystem.InputActionAsset>(PackageAssets.Actions),
                                                           AssetDatabase.LoadAssetAtPath<ControlFeelAsset>(PackageAssets.DefaultPreset)).gameObject;
            player.SetActive(true);
            Undo.RegisterCreatedObjectUndo(player, "Create SMGDiff Player");
            Selection.activeObject = player;
        }

        [MenuItem("SMGDiff/Show Recordings Folder", priority = 20)]
        static void ShowRecordingsFolder()
        {
            string folder = SessionClient.RecordingFolder();
            System.IO.Directory.CreateDirectory(folder);
            EditorUtility.RevealInFinder(folder);
        }
    }
}
