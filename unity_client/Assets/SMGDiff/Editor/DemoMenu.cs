using SMGDiff.Unity;
using UnityEditor;
using UnityEditor.SceneManagement;
using UnityEngine;
using UnityEngine.SceneManagement;

namespace SMGDiff.Editor
{
    /// <summary>
    /// The SMGDiff menu, and a first-time help: a project opened on an empty untitled scene
    /// opens the demo scene, so a fresh clone is one Play press from a footballer.
    /// </summary>
    [InitializeOnLoad]
    static class DemoMenu
    {
        const string DemoScenePath = "Assets/SMGDiff/Scenes/Demo.unity";
        const string CheckedKey = "SMGDiff.DemoSceneChecked";

        static DemoMenu()
        {
            EditorApplication.delayCall += OpenDemoOnFirstLoad;
        }

        static void OpenDemoOnFirstLoad()
        {
            // Once per editor session, and never over a scene someone is working on.
            // Never in batch mode (CI's -runTests, command-line builds): nobody is there to see a scene.
            if (Application.isBatchMode || SessionState.GetBool(CheckedKey, false)) return;
            SessionState.SetBool(CheckedKey, true);
            Scene active = SceneManager.GetActiveScene();
            if (!string.IsNullOrEmpty(active.path) || active.isDirty || EditorApplication.isPlayingOrWillChangePlaymode) return;
            EditorSceneManager.OpenScene(DemoScenePath);
        }

        [MenuItem("SMGDiff/Open Demo Scene", priority = 0)]
        static void OpenDemoScene()
        {
            if (EditorSceneManager.SaveCurrentModifiedScenesIfUserWantsTo()) EditorSceneManager.OpenScene(DemoScenePath);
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
