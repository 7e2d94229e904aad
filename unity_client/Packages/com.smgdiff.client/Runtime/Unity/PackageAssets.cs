namespace SMGDiff.Unity
{
    /// <summary>Where the package's own assets are, for the editor's menu and the PlayMode tests (AssetDatabase paths).</summary>
    public static class PackageAssets
    {
        public const string Root = "Packages/com.smgdiff.client";
        public const string Actions = Root + "/Runtime/Input/SMGDiffControls.inputactions";
        public const string DefaultPreset = Root + "/Runtime/Presets/Default.asset";

        /// <summary>
        /// The GUID of the Demo sample's scene (Samples~/Demo/Demo.unity.meta, written by
        /// tools/demo_sample.py): Package Manager's Import keeps it, so the imported scene is found
        /// by it wherever Import put it (Assets/Samples/SMGDiff-RT Client/VERSION/Demo/).
        /// </summary>
        public const string DemoSampleSceneGuid = "43da8413ad766dfab899a2a4b7d4704e";
    }
}
