using System;
using System.IO;
using NUnit.Framework;

namespace SMGDiff.Tests
{
    /// <summary>
    /// Where the tests find what lives outside the Unity project: the repository root (with
    /// protocol/vectors, the Python server and the shipped model). build.sh sets SMGDIFF_REPO;
    /// Unity's Test Runner runs in unity_client/, so walking up from there finds it too. In a
    /// project elsewhere (the package installed by git URL) nothing here throws: the tests that
    /// need these files show as ignored with NotInRepository as the reason.
    /// </summary>
    static class RepositoryPaths
    {
        const string Marker = "protocol/PROTOCOL.md";

        /// <summary>The repository root, or null when this project is not inside the repository and SMGDIFF_REPO is unset.</summary>
        public static string Root
        {
            get
            {
                var fromEnvironment = Environment.GetEnvironmentVariable("SMGDIFF_REPO");
                if (!string.IsNullOrEmpty(fromEnvironment)) return Path.GetFullPath(fromEnvironment);
                foreach (var start in new[] { Directory.GetCurrentDirectory(), Path.GetDirectoryName(typeof(RepositoryPaths).Assembly.Location) })
                {
                    for (var directory = new DirectoryInfo(start); directory != null; directory = directory.Parent)
                    {
                        if (File.Exists(Path.Combine(directory.FullName, Marker))) return directory.FullName;
                    }
                }
                return null;
            }
        }

        /// <summary>Why a test that needs the repository is ignored (shown in the Test Runner).</summary>
        public const string NotInRepository =
            "needs the SMGDiff-RT repository (protocol/vectors, the Python server): this project is not inside it " +
            "(no " + Marker + " above it) and SMGDIFF_REPO is not set";

        /// <summary>protocol/vectors, or SMGDIFF_VECTORS when set; null outside the repository.</summary>
        public static string Vectors
        {
            get
            {
                var fromEnvironment = Environment.GetEnvironmentVariable("SMGDIFF_VECTORS");
                if (!string.IsNullOrEmpty(fromEnvironment)) return fromEnvironment;
                return Root == null ? null : Path.Combine(Root, "protocol", "vectors");
            }
        }

        /// <summary>The `smgdiff` command of the repository's virtual environment (made by `make setup`).</summary>
        public static string ServerCommand => Root == null ? null : Path.Combine(Root, ".venv", "bin", "smgdiff");

        /// <summary>The model the live tests serve: SMGDIFF_TEST_MODEL (tests/test_csharp.py passes a tiny one) or models/demo.</summary>
        public static string Model
        {
            get
            {
                var fromEnvironment = Environment.GetEnvironmentVariable("SMGDIFF_TEST_MODEL");
                if (!string.IsNullOrEmpty(fromEnvironment)) return fromEnvironment;
                return Root == null ? null : Path.Combine(Root, "models", "demo");
            }
        }

        /// <summary>The vector file `name`.json; ignores the calling test outside the repository.</summary>
        public static string Vector(string name) => Path.Combine(VectorFolder(), name + ".json");

        /// <summary>The vectors' folder; ignores the calling test outside the repository.</summary>
        public static string VectorFolder()
        {
            if (Vectors == null) Assert.Ignore(NotInRepository);
            return Vectors;
        }

        /// <summary>Ignores the calling test when the Python server is not installed (Unity without the repository's venv).</summary>
        public static void RequireServer()
        {
            if (Root == null) Assert.Ignore(NotInRepository);
            if (!File.Exists(ServerCommand)) Assert.Ignore("no Python server at " + ServerCommand + "; run `make setup` in the repository");
        }
    }
}
