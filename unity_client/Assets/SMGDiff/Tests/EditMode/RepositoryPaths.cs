using System;
using System.IO;
using NUnit.Framework;

namespace SMGDiff.Tests
{
    /// <summary>
    /// Where the tests find what lives outside the Unity project: the repository root (with
    /// protocol/vectors, the Python server and the shipped model). build.sh sets SMGDIFF_REPO;
    /// Unity's Test Runner runs in unity_client/, so walking up from there finds it too.
    /// </summary>
    static class RepositoryPaths
    {
        const string Marker = "protocol/PROTOCOL.md";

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
                throw new InvalidOperationException("cannot find the repository root (a folder with " + Marker + ") above " +
                                                    Directory.GetCurrentDirectory() + "; set SMGDIFF_REPO");
            }
        }

        /// <summary>protocol/vectors, or SMGDIFF_VECTORS when set.</summary>
        public static string Vectors
        {
            get
            {
                var fromEnvironment = Environment.GetEnvironmentVariable("SMGDIFF_VECTORS");
                return string.IsNullOrEmpty(fromEnvironment) ? Path.Combine(Root, "protocol", "vectors") : fromEnvironment;
            }
        }

        /// <summary>The `smgdiff` command of the repository's virtual environment (made by `make setup`).</summary>
        public static string ServerCommand => Path.Combine(Root, ".venv", "bin", "smgdiff");

        /// <summary>The model the live tests serve: SMGDIFF_TEST_MODEL (tests/test_csharp.py passes a tiny one) or models/demo.</summary>
        public static string Model
        {
            get
            {
                var fromEnvironment = Environment.GetEnvironmentVariable("SMGDIFF_TEST_MODEL");
                return string.IsNullOrEmpty(fromEnvironment) ? Path.Combine(Root, "models", "demo") : fromEnvironment;
            }
        }

        /// <summary>Ignores the calling test when the Python server is not installed (Unity without the repository's venv).</summary>
        public static void RequireServer()
        {
            if (!File.Exists(ServerCommand)) Assert.Ignore("no Python server at " + ServerCommand + "; run `make setup` in the repository");
        }
    }
}
