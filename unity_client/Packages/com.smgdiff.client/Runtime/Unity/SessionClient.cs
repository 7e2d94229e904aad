using System;
using System.IO;
using System.Text;
using SMGDiff.Core.Control;
using SMGDiff.Core.Net;
using SMGDiff.Core.Playback;
using SMGDiff.Core.Protocol;
using SMGDiff.Core.Session;
using UnityEngine;

namespace SMGDiff.Unity
{
    /// <summary>
    /// The connection component: owns a ServerConnection (whose threads do all network work),
    /// moves its messages into a ClientSession on the main thread, sends each frame's control,
    /// sends ControlFeel edits live as `config`, and records sessions for `smgdiff replay`.
    /// </summary>
    [RequireComponent(typeof(ControlInputReader))]
    public sealed class SessionClient : MonoBehaviour
    {
        [Header("Server (smgdiff serve)")]
        public string Host = "127.0.0.1";
        [Tooltip("The server's plain TCP port.")]
        public int Port = 5556;
        [Tooltip("Only for a server bound off loopback.")]
        public string Token = "";
        [Tooltip("Seed of the session's random generator: the same seed and input give the same motion.")]
        public long Seed;

        [Header("Feel")]
        [Tooltip("The ControlFeel preset; edit it in Play mode and the server follows.")]
        public ControlFeelAsset Feel;
        [Tooltip("What a key press or stick push means (the client's half of control feel).")]
        public ControlMappingSettings Mapping = new ControlMappingSettings();

        [Header("Playback")]
        [Tooltip("Frames queued beyond the one on screen (the least, with Adaptive Lead): each is 1/30 s of latency and of cover against a late reply.")]
        [Range(1, 10)] public int LeadFrames = 2;
        [Tooltip("Raise the lead to cover the measured p99 round trip (up to Max Lead Frames), so replies arrive before their frame is due.")]
        public bool AdaptiveLead = true;
        [Range(1, 15)] public int MaxLeadFrames = 8;
        [Tooltip("Seconds until the jump at a generation seam has halved; 0 shows seams as they are.")]
        [Range(0f, 0.5f)] public float InertializationHalflife = 0.12f;
        [Tooltip("Server messages handled per frame at most, so a burst after a stall cannot hold up a frame.")]
        public int MaxMessagesPerFrame = 64;

        [Tooltip("The camera whose yaw makes directions camera-relative; the main camera when empty.")]
        public Transform CameraTransform;

        public ServerConnection Connection { get; private set; }
        public ControlInputReader Controls { get; private set; }
        public ClientSession Session { get; private set; }

        /// <summary>The file being recorded, or null.</summary>
        public string RecordingPath { get; private set; }

        /// <summary>Where the latest recording went, for the HUD; null before one.</summary>
        public string LastRecording { get; private set; }

        bool feelEdited, failureLogged, fallbackLogged;
        string loggedNotes = "";

        void Awake()
        {
            Controls = GetComponent<ControlInputReader>();
            Session = new ClientSession(Mapping);
            Session.SessionStarted += started =>
            {
                feelEdited = true;
                if (started.Welcome.ResumeFailed != null) Debug.LogWarning("SMGDiff: " + Connection.LastProblem + "; the player starts over.", this);
            };
        }

        // Start, not Awake or OnEnable: a SessionClient added from code gets its fields set first.
        void Start()
        {
            if (Feel != null) Feel.Edited += OnFeelEdited;
            Connection = new ServerConnection(new ConnectionSettings
            {
                Host = Host,
                Port = Port,
                Token = string.IsNullOrEmpty(Token) ? null : Token,
                Seed = Seed,
                Client = "smgdiff-unity " + Application.version + " (Unity " + Application.unityVersion + ")",
                Feel = Feel != null ? Session.Feel.HelloFeel(Feel.Feel) : null,
            });
            LogFeelNotes();
            Connection.Start();
        }

        /// <summary>The enabled SessionClient, for the editor's inspectors (no scene search on every repaint); null when none.</summary>
        public static SessionClient Active { get; private set; }

        void OnEnable()
        {
            Active = this;
#if UNITY_EDITOR
            UnityEditor.AssemblyReloadEvents.beforeAssemblyReload += StopBeforeScriptReload;
#endif
        }

        void OnDisable()
        {
            if (Active == this) Active = null;
#if UNITY_EDITOR
            UnityEditor.AssemblyReloadEvents.beforeAssemblyReload -= StopBeforeScriptReload;
#endif
        }

#if UNITY_EDITOR
        // "Recompile And Continue Playing" reloads scripts in the middle of play: the connection's
        // threads and the session (plain C# objects Unity does not serialize) would be lost and
        // the views left without a session. End the session cleanly and stop play instead.
        void StopBeforeScriptReload()
        {
            if (!Application.isPlaying) return;
            EndForScriptReload();
            UnityEditor.EditorApplication.isPlaying = false;
        }
#endif

        /// <summary>
        /// What a script reload during Play does to the session before Play stops: says why in the
        /// console, with how to avoid it, and ends the session with bye, so the server frees it at
        /// once; the views then show nothing more. Internal for the PlayMode tests, which cannot let
        /// Play stop under them.
        /// </summary>
        internal void EndForScriptReload()
        {
            Debug.LogError("SMGDiff: scripts were recompiled during Play, which ends the session; Play mode stops. " +
                           "To keep playing while you edit, set Preferences > General > Script Changes While Playing " +
                           "to \"Recompile After Finished Playing\".", this);
            EndSession();
        }

        void OnDestroy()
        {
            if (Feel != null) Feel.Edited -= OnFeelEdited;
            EndSession();
        }

        void EndSession()
        {
            if (Connection == null) return;
            // Bye lets the server free the session now rather than at its idle timeout; the
            // short wait (only when leaving Play mode) lets it go out before the socket closes.
            Connection.Close();
            Connection.WaitForExit(TimeSpan.FromMilliseconds(500));
            Connection.Dispose();
            Connection = null;
        }

        void OnFeelEdited(ControlFeelAsset asset) => feelEdited = true;

        /// <summary>Switches to another preset while playing; the server is brought to it at once.</summary>
        public void UseFeel(ControlFeelAsset preset)
        {
            if (Feel != null) Feel.Edited -= OnFeelEdited;
            Feel = preset;
            if (Feel != null) Feel.Edited += OnFeelEdited;
            feelEdited = true;
        }

        void Update()
        {
            if (Connection == null) return;
            for (int handled = 0; handled < MaxMessagesPerFrame && Connection.TryReceive(out Message message); handled++)
                Session.Receive(message);
            if (Connection.State == ConnectionState.Failed && !failureLogged)
            {
                // The HUD shows it too; the console keeps it after Play mode ends.
                failureLogged = true;
                Debug.LogError("SMGDiff: " + Connection.LastProblem + ". Not retrying: fix the cause and press Play again.", this);
            }
            if (Connection.FeelFallback != null && !fallbackLogged)
            {
                fallbackLogged = true;
                Debug.LogWarning("SMGDiff: " + Connection.FeelFallback + ". A newer smgdiff serve plays them.", Feel);
            }
            if (Session.Welcome == null) return;

            if (feelEdited && Feel != null && Connection.InSession)
            {
                MsgValue changes = Session.Feel.ChangesFor(Feel.Feel);
                if (changes == null || Connection.SendConfig(changes) >= 0) feelEdited = false;
                LogFeelNotes();
            }
            if (Controls.ResetPressed) Connection.SendReset();
            if (Controls.RecordPressed) ToggleRecording();

            Session.Mapping = Mapping;
            Session.LeadFrames = AdaptiveLead
                ? PlaybackLead.For(Connection.Latency.RoundTrip, Session.Welcome.Fps, LeadFrames, Math.Max(LeadFrames, MaxLeadFrames))
                : LeadFrames;
            Session.InertializationHalflife = InertializationHalflife;
            ControlMessage control = Session.Tick(Controls.Read(CameraYaw(), Session.Skills), Time.deltaTime);
            if (control != null && Connection.SendControl(control) >= 0) Session.Sent(control);
        }

        // What the server's feel schema made of the preset (a value clamped, a field left out), once per change.
        void LogFeelNotes()
        {
            string notes = string.Join("\n", Session.Feel.Notes);
            if (notes == loggedNotes) return;
            loggedNotes = notes;
            if (notes.Length > 0) Debug.LogWarning("SMGDiff: the preset " + (Feel != null ? Feel.name : "") + " was adjusted to what the server accepts:\n" + notes, Feel);
        }

        float CameraYaw()
        {
            Transform view = CameraTransform != null ? CameraTransform : Camera.main != null ? Camera.main.transform : null;
            return view != null ? view.eulerAngles.y : 0f;
        }

        public bool IsRecording => RecordingPath != null;

        /// <summary>Starts or stops writing this session's input as a recording (PROTOCOL.md section 8).</summary>
        public void ToggleRecording()
        {
            if (IsRecording)
            {
                Connection.StopRecording();
                LastRecording = RecordingPath;
                RecordingPath = null;
                Debug.Log("Recording saved to " + LastRecording + ". Check it with: smgdiff replay " + LastRecording, this);
                return;
            }
            string folder = RecordingFolder();
            Directory.CreateDirectory(folder);
            string name = "unity-" + DateTime.Now.ToString("yyyyMMdd-HHmmss");
            string path = Path.Combine(folder, name + ".jsonl");
            // The checks every recording can promise; add skills_played, min_travel_m and the rest
            // by hand in the header once you know what the recording shows.
            MsgValue assertions = MsgValue.Map().Add("finite", true).Add("min_height_m", -0.05).Build();
            var writer = new StreamWriter(path, false, new UTF8Encoding(false));
            if (!Connection.StartRecording(writer, name, assertions))
            {
                writer.Dispose();
                File.Delete(path);
                Debug.LogWarning("Not recording: there is no session yet (is `make serve` running?).", this);
                return;
            }
            RecordingPath = path;
        }

        /// <summary>
        /// In the editor of the repository's demo project, the repository's tests/recordings/ (where
        /// a recording becomes a CI test once committed); in a player build or any other project,
        /// the persistent data folder (RecordingLocation).
        /// </summary>
        public static string RecordingFolder() => RecordingLocation.Folder(Application.dataPath, Application.isEditor, Application.persistentDataPath);
    }
}
