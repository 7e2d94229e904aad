using System;
using System.IO;
using NUnit.Framework;
using SMGDiff.Core.Net;

namespace SMGDiff.Tests
{
    /// <summary>Where SessionClient writes a recording: the repository's tests/recordings from its demo project's editor, else the persistent data folder.</summary>
    [TestFixture]
    public class RecordingLocationTests
    {
        string root, persistent;

        [SetUp]
        public void MakeFolders()
        {
            root = Path.Combine(Path.GetTempPath(), "smgdiff-recordings-" + Guid.NewGuid().ToString("N"));
            persistent = Path.Combine(root, "persistent");
            Directory.CreateDirectory(persistent);
        }

        [TearDown]
        public void RemoveFolders() { Directory.Delete(root, true); }

        /// <summary>Makes root/`path` (a file when it ends in .md) and returns the full path.</summary>
        string Make(string path)
        {
            string full = Path.Combine(root, path);
            if (full.EndsWith(".md", StringComparison.Ordinal))
            {
                Directory.CreateDirectory(Path.GetDirectoryName(full));
                File.WriteAllText(full, "# the protocol");
            }
            else Directory.CreateDirectory(full);
            return full;
        }

        string Repository()
        {
            Make("repo/protocol/PROTOCOL.md");
            Make("repo/tests");
            return Make("repo/unity_client/Assets");
        }

        [Test]
        public void TheRepositorysDemoProjectRecordsIntoTestsRecordingsInTheEditor()
        {
            string assets = Repository();
            string expected = Path.Combine(root, "repo", "tests", "recordings");
            Assert.AreEqual(expected, RecordingLocation.Folder(assets, true, persistent));
            Assert.AreEqual(expected, RecordingLocation.Folder(assets + Path.DirectorySeparatorChar, true, persistent), "a trailing separator");
        }

        [Test]
        public void APlayerBuildRecordsIntoItsPersistentDataFolder()
        {
            Assert.AreEqual(Path.Combine(persistent, "recordings"), RecordingLocation.Folder(Repository(), false, persistent));
        }

        [TestCase("two levels below a folder with tests/ (the old rule took it for the repository)", "work/MyGame/Assets", new[] { "work/tests" })]
        [TestCase("no protocol/PROTOCOL.md", "repo/unity_client/Assets", new[] { "repo/tests" })]
        [TestCase("another project of the repository", "repo/MyGame/Assets", new[] { "repo/tests", "repo/protocol/PROTOCOL.md" })]
        [TestCase("no tests/", "repo/unity_client/Assets", new[] { "repo/protocol/PROTOCOL.md" })]
        public void AProjectElsewhereRecordsIntoThePersistentDataFolder(string where, string project, string[] around)
        {
            foreach (string path in around) Make(path);
            string assets = Make(project);
            Assert.IsNull(RecordingLocation.RepositoryOf(assets), where);
            Assert.AreEqual(Path.Combine(persistent, "recordings"), RecordingLocation.Folder(assets, true, persistent));
        }

        [Test]
        public void NoDataPathMeansThePersistentDataFolder()
        {
            Assert.AreEqual(Path.Combine(persistent, "recordings"), RecordingLocation.Folder(null, true, persistent));
        }

        [Test]
        public void ThisRepositorysDemoProjectIsRecognised()
        {
            if (RepositoryPaths.Root == null) Assert.Ignore(RepositoryPaths.NotInRepository);
            string assets = Path.Combine(RepositoryPaths.Root, "unity_client", "Assets");
            Assert.AreEqual(Path.GetFullPath(RepositoryPaths.Root).TrimEnd(Path.DirectorySeparatorChar), RecordingLocation.RepositoryOf(assets));
        }
    }
}
