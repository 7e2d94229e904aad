using System;
using System.Collections;
using System.Text.RegularExpressions;
using NUnit.Framework;
using SMGDiff.Unity;
using UnityEngine;
using UnityEngine.InputSystem;
using UnityEngine.TestTools;
using Object = UnityEngine.Object;

namespace SMGDiff.Tests
{
    /// <summary>
    /// PlayMode smoke tests: the drop-in player as GameObject > SMGDiff Player makes it
    /// (DemoBootstrap.CreatePlayer with the package's input actions and Default preset, the pitch
    /// built) against FakeMotionServer, W held by script (ControlInputReader.Scripted). They run
    /// only in Unity's Test Runner (PlayMode tab); CI compiles them against tools/unity-stubs, and
    /// FakeMotionServerTests plays the same scenarios on the engine-free Core under mono, so what
    /// is left to these coroutines is the MonoBehaviours: that they build, connect, pose and
    /// survive without throwing.
    /// </summary>
    public class PlayerSmokeTests
    {
        const double WaitSeconds = 10;
        FakeMotionServer server;
        DemoBootstrap player;

        [SetUp]
        public void StartServer() { server = new FakeMotionServer(); }

        [UnityTearDown]
        public IEnumerator StopAll()
        {
            // A frame for OnDestroy (the session's bye) before the server goes.
            if (player != null) Object.Destroy(player.gameObject);
            yield return null;
            server.Dispose();
            Assert.IsNull(server.Problem, "the fake server's thread");
        }

        /// <summary>The player, set up as the menu sets it up, pointed at the fake server and awake.</summary>
        SessionClient StartPlayer()
        {
#if UNITY_EDITOR
            var actions = UnityEditor.AssetDatabase.LoadAssetAtPath<InputActionAsset>(PackageAssets.Actions);
            var preset = UnityEditor.AssetDatabase.LoadAssetAtPath<ControlFeelAsset>(PackageAssets.DefaultPreset);
#else
            InputActionAsset actions = null;
            ControlFeelAsset preset = null;
            Assert.Ignore("runs in the editor's Play mode: the package's input actions and preset are loaded with AssetDatabase");
#endif
            Assert.IsNotNull(actions, PackageAssets.Actions);
            Assert.IsNotNull(preset, PackageAssets.DefaultPreset);
            player = DemoBootstrap.CreatePlayer(actions, preset);
            var client = player.GetComponent<SessionClient>();
            client.Port = server.Port;
            player.GetComponent<ControlInputReader>().Scripted = FakeMotionServer.ForwardHeld;
            player.gameObject.SetActive(true);
            return client;
        }

        /// <summary>The figure's pelvis; null until the welcome has described the skeleton.</summary>
        Transform Pelvis => player != null && player.Figure != null ? player.Figure.Root : null;

        float PelvisZ => Pelvis != null ? Pelvis.position.z : 0f;

        /// <summary>Waits frame by frame until `condition` holds or 10 s have passed; the test asserts which.</summary>
        static WaitUntil UntilOrTimeout(Func<bool> condition)
        {
            var clock = System.Diagnostics.Stopwatch.StartNew();
            return new WaitUntil(() => condition() || clock.Elapsed.TotalSeconds > WaitSeconds);
        }

        [UnityTest]
        public IEnumerator HeldInputWalksThePelvis()
        {
            StartPlayer();
            yield return UntilOrTimeout(() => PelvisZ > 1f);
            Assert.Greater(PelvisZ, 1f, "W held walks the pelvis 1 m along +Z within 10 s");
            Assert.AreEqual(0f, Pelvis.position.x, 0.01f, "straight ahead");
        }

        [UnityTest]
        public IEnumerator AReconnectKeepsThePlayerWalking()
        {
            SessionClient client = StartPlayer();
            yield return UntilOrTimeout(() => PelvisZ > 0.5f);
            Assert.Greater(PelvisZ, 0.5f, "walking before the drop");
            Transform pelvis = Pelvis;
            server.DropConnection();
            float dropped = PelvisZ;
            yield return UntilOrTimeout(() => client.Connection.Reconnects == 1 && client.Connection.InSession && PelvisZ > dropped + 1f);
            Assert.AreEqual(1, server.Resumes, "the reconnect resumed the session");
            Assert.IsTrue(client.Connection.InSession);
            Assert.Greater(PelvisZ, dropped + 1f, "the pelvis walks on after the reconnect");
            Assert.AreSame(pelvis, Pelvis, "the same figure: no new session was started");
        }

        [UnityTest]
        public IEnumerator AScriptReloadEndsTheSessionCleanlyAndTheNextPlayWalks()
        {
            SessionClient client = StartPlayer();
            yield return UntilOrTimeout(() => PelvisZ > 0.5f);
            Assert.Greater(PelvisZ, 0.5f, "walking before the reload");

            // What SessionClient does before scripts reload in Play (the editor then stops Play,
            // which a test cannot let happen under it).
            LogAssert.Expect(LogType.Error, new Regex("scripts were recompiled during Play.*Script Changes While Playing"));
            client.EndForScriptReload();
            Assert.IsNull(client.Connection, "the connection is closed and let go");
            yield return UntilOrTimeout(() => server.Byes == 1);
            Assert.AreEqual(1, server.Byes, "the server was told (bye), so it frees the session at once");
            float stopped = PelvisZ;
            // The views, HUD and camera go on for a second without a connection: nothing may throw
            // (the Test Runner fails a test on any error it did not expect) and nothing plays.
            for (int frame = 0; frame < 60; frame++) yield return null;
            Assert.AreEqual(stopped, PelvisZ, 1e-4f, "nothing plays once the session has ended");

            // Play pressed again: a new player, a new session, walking from the kick-off spot.
            Object.Destroy(player.gameObject);
            yield return null;
            StartPlayer();
            yield return UntilOrTimeout(() => PelvisZ > 1f);
            Assert.Greater(PelvisZ, 1f, "the next player walks");
            Assert.AreEqual(0, server.Resumes, "a new session, not the old one resumed");
            Assert.AreEqual(2, server.Connections);
        }
    }
}
