using System.Globalization;
using SMGDiff.Core.Net;
using SMGDiff.Core.Session;
using UnityEngine;

namespace SMGDiff.Unity
{
    /// <summary>
    /// The heads-up display: connection state, round trip, model time, the skill playing, the
    /// input, the playback buffer, the feel's status, and the record, reset and debug buttons.
    /// </summary>
    public sealed class SessionHud : MonoBehaviour
    {
        public SessionClient Client;
        public DebugDrawing Drawing;
        public bool Visible = true;

        static readonly CultureInfo Invariant = CultureInfo.InvariantCulture;

        // OnGUI runs at least twice a frame (layout, then repaint); the figures are read once a frame.
        int summarisedFrame = -1;
        LatencySummary roundTrip, model;

        void OnGUI()
        {
            if (!Visible || Client == null || Client.Connection == null) return;
            ServerConnection connection = Client.Connection;
            ClientSession session = Client.Session;

            GUILayout.BeginArea(new Rect(10f, 10f, 460f, 320f), GUI.skin.box);
            GUILayout.Label("SMGDiff-RT   " + State(connection));
            if (connection.LastProblem != null && !connection.InSession) GUILayout.Label(connection.LastProblem);
            if (session.Welcome != null)
            {
                if (summarisedFrame != Time.frameCount)
                {
                    summarisedFrame = Time.frameCount;
                    roundTrip = connection.Latency.RoundTrip;
                    model = connection.Latency.ModelTime;
                }
                GUILayout.Label(string.Format(Invariant, "round trip  p50 {0:0.0} ms   p99 {1:0.0} ms", roundTrip.P50, roundTrip.P99));
                GUILayout.Label(string.Format(Invariant, "model  p50 {0:0.0} ms   latest tick {1:0.0} ms, batch {2}",
                    model.P50, session.LatestTimings?.TickMs ?? 0, session.LatestTimings?.Batch ?? 0));
                string skill = session.HasPose ? session.Pose.Skill : "-";
                GUILayout.Label(string.Format(Invariant, "skill {0}   asking {1}   intensity {2:0.00}{3}",
                    skill, session.Input.Skill, session.Input.Intensity, session.OffBall ? "   (off the ball)" : ""));
                if (session.HasPose)
                    GUILayout.Label(string.Format(Invariant, "frame {0:0.0}   queued {1} (lead {2}{3})   late {4}   ball control {5:0.00}",
                        session.Buffer.Position, session.Buffer.QueuedFrames - 1, session.LeadFrames, Client.AdaptiveLead ? ", adaptive" : "",
                        session.Buffer.StarvedRenderFrames, session.Pose.BallControl));
                GUILayout.Label(FeelStatus(session));
                if (connection.FeelFallback != null) GUILayout.Label(connection.FeelFallback);
                if (session.LatestError != null) GUILayout.Label("server: " + session.LatestError);
            }
            if (Client.IsRecording) GUILayout.Label("recording to " + Client.RecordingPath);
            else if (Client.LastRecording != null) GUILayout.Label("saved " + Client.LastRecording);

            GUILayout.BeginHorizontal();
            if (GUILayout.Button(Client.IsRecording ? "Stop recording (F9)" : "Record (F9)")) Client.ToggleRecording();
            if (GUILayout.Button("Reset (Backspace)")) connection.SendReset();
            if (Drawing != null && GUILayout.Button(Drawing.Visible ? "Hide debug (F1)" : "Show debug (F1)")) Drawing.Visible = !Drawing.Visible;
            GUILayout.EndHorizontal();
            GUILayout.EndArea();
        }

        string State(ServerConnection connection)
        {
            string where = Client.Host + ":" + Client.Port;
            switch (connection.State)
            {
                case ConnectionState.Connected:
                    return "connected to " + where + (connection.Reconnects > 0 ? "  (reconnected " + connection.Reconnects + "x)" : "");
                case ConnectionState.Connecting:
                case ConnectionState.Handshaking:
                    return "connecting to " + where + "...";
                case ConnectionState.WaitingToRetry:
                    return "no server at " + where + ": retrying (start it with `make serve`)";
                case ConnectionState.Failed:
                    return "stopped: no more tries with " + where + " (why is below and in the console)";
                default:
                    return connection.State.ToString().ToLowerInvariant();
            }
        }

        string FeelStatus(ClientSession session)
        {
            string preset = Client.Feel != null ? Client.Feel.name : "server defaults";
            if (session.Feel.Refusal != null) return "feel " + preset + ": the server refused the last change: " + session.Feel.Refusal;
            string adjusted = session.Feel.Notes.Count > 0 ? "   " + session.Feel.Notes.Count + " values adjusted to the server's ranges (see the console)" : "";
            return "feel " + preset + (session.Feel.Accepted > 0 ? "   (" + session.Feel.Accepted + " live changes accepted)" : "") + adjusted;
        }
    }
}
