namespace SMGDiff.Unity
{
    /// <summary>Where the package's own assets are, for the editor's menu and the PlayMode tests (AssetDatabase paths).</summary>
    public static class PackageAssets
    {
        public const string Root = "Packages/com.smgdiff.client";
        public const string Actions = Root + "/Runtime/Input/SMGDiffControls.inputactions";
        public const string DefaultPreset = Root + "/Runtime/Presets/Default.asset";
    }
}
