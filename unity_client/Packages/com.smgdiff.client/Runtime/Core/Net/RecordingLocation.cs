using System.IO;

namespace SMGDiff.Core.Net
{
    /// <summary>
    /// Where the Unity client writes a recording: in the editor of the repository's own demo
    /// project, the repository's tests/recordings/ (where a recording becomes a CI test once
    /// committed); anywhere else (a player build, or a project of its own that installed the
    /// package) the player's persistent data folder. The repository is recognised by its layout,
    /// not by a folder two levels up that merely has a tests/ folder.
    /// </summary>
    public static class RecordingLocation
    {
        /// <summary>The folder for recordings. `dataPath` and `persistentDataPath` are Unity's Application paths.</summary>
        public static string Folder(string dataPath, bool inEditor, string persistentDataPath)
        {
            string repository = inEditor ? RepositoryOf(dataPath) : null;
            return repository != null ? Path.Combine(repository, "tests", "recordings") : Path.Combine(persistentDataPath, "recordings");
        }

        /// <summary>The SMGDiff-RT repository whose unity_client/ project `dataPath` (its Assets folder) is, or null.</summary>
        public static string RepositoryOf(string dataPath)
        {
            if (string.IsNullOrEmpty(dataPath)) return null;
            string assets = Path.GetFullPath(dataPath).TrimEnd(Path.DirectorySeparatorChar, Path.AltDirectorySeparatorChar);
            DirectoryInfo project = Directory.GetParent(assets);
            DirectoryInfo repository = project?.Parent;
            if (repository == null || project.Name != "unity_client" || Path.GetFileName(assets) != "Assets") return null;
            bool isIt = File.Exists(Path.Combine(repository.FullName, "protocol", "PROTOCOL.md")) &&
                        Directory.Exists(Path.Combine(repository.FullName, "tests"));
            return isIt ? repository.FullName : null;
        }
    }
}
