// COMPILE-ONLY STUB of the part of the Unity Test Framework (com.unity.test-framework, assembly
// UnityEngine.TestRunner) that the PlayMode tests (Tests/Runtime) use. Nothing here runs: every
// member throws, and the attributes do nothing under NUnit 2.6, so these tests compile here and run
// only in Unity's Test Runner. Signatures follow the package's scripting reference; in Unity the
// attributes derive from NUnit 3's NUnitAttribute, which NUnit 2.6 lacks.
using System;
using System.Text.RegularExpressions;

namespace UnityEngine.TestTools
{
    /// <summary>A test that is a coroutine (IEnumerator): in Play mode it runs over frames.</summary>
    [AttributeUsage(AttributeTargets.Method)]
    public class UnityTestAttribute : Attribute { }

    /// <summary>A TearDown that is a coroutine.</summary>
    [AttributeUsage(AttributeTargets.Method)]
    public class UnityTearDownAttribute : Attribute { }

    public static class LogAssert
    {
        public static void Expect(LogType type, string message) => throw null;
        public static void Expect(LogType type, Regex message) => throw null;
    }
}
