using System;
using System.Collections.Generic;
using System.Globalization;
using System.IO;
using System.Text;
using System.Threading;
using SMGDiff.Core.Net;
using SMGDiff.Core.Control;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Headless
{
    /// <summary>
    /// A console client built from Core alone: it connects to a real server, plays every skill
    /// with scripted input at the server's fps, checks each frame and prints a latency report.
    /// CI runs it against `smgdiff serve` (tests/test_csharp.py).
    /// </summary>
    static class HeadlessClient
    {
        const string ClientName = "smgdiff-headless 0.1.0";
        const double ConnectWaitSeconds = 30;
        /// <summary>At most one second of frames asked for and not yet answered, so a slow server is not flooded.</summary>
        const double MaxOutstandingSeconds = 1.0;

        static int Main(string[] args)
        {
            Options options;
            try
            {
                options = Options.Parse(args);
            }
            catch (ArgumentException error)
            {
                bool help = error.Message.Length == 0;
                (help ? Console.Out : Console.Error).WriteLine(help ? Options.Usage : "smgdiff-headless: error: " + error.Message + "\n" + Options.Usage);
                return help ? 0 : 2;
            }
            using (var connection = new ServerConnection(new ConnectionSettings
            {
                Host = options.Host, Port = options.Port, Client = ClientName, Seed = options.Seed,
            }))
            {
                Console.WriteLine("smgdiff-headless: connecting to " + options.Host + ":" + options.Port + " ...");
                connection.Start();
                if (!WaitForSession(connection))
                {
                    Console.Error.WriteLine("smgdiff-headless: error: no session with " + options.Host + ":" + options.Port +
                                            " within " + ConnectWaitSeconds + " s: " + (connection.LastProblem ?? "no answer") +
                                            "\n  Is `smgdiff serve --tcp-port " + options.Port + "` running?");
                    return 2;
                }
                int status = Play(connection, options);
                connection.Close();
                connection.WaitForExit(TimeSpan.FromSeconds(5));
                return status;
            }
        }

        static bool WaitForSession(ServerConnection connection)
        {
            double deadline = connection.Now + ConnectWaitSeconds;
            while (!connection.InSession && connection.State != ConnectionState.Failed && connection.Now < deadline) Thread.Sleep(10);
            return connection.InSession;
        }

        static int Play(ServerConnection connection, Options options)
        {
            var welcome = connection.Welcome;
            var checker = new FrameChecker(welcome, options.MinHeight);
            var script = new ScriptedInput(SkillTable.FromWelcome(welcome), options.Seconds);
            Console.WriteLine("  session " + welcome.Session + " with " + welcome.Server + " (protocol " + welcome.Version + "), seed " + welcome.Seed);
            Console.WriteLine("  " + welcome.JointCount + " joints at " + welcome.Fps + " fps; skills " + string.Join(", ", welcome.Skills));
            while (connection.TryReceive(out _)) { }
            if (options.RecordPath != null && !StartRecording(connection, options, welcome, checker)) return 2;

            int total = (int)Math.Round(options.Seconds * welcome.Fps);
            int maxOutstanding = Math.Max(1, (int)(MaxOutstandingSeconds * welcome.Fps));
            var outstanding = new Dictionary<long, int>();
            double start = connection.Now;
            double deadline = start + options.Seconds * 3 + 30;
            int sent = 0;
            while (sent < total || outstanding.Count > 0)
            {
                Receive(connection, checker, outstanding);
                if (!connection.InSession)
                {
                    checker.Fail("the connection was lost: " + connection.LastProblem);
                    break;
                }
                if (connection.Now > deadline)
                {
                    checker.Fail(outstanding.Count + " controls got no reply within " + (deadline - start) + " s");
                    break;
                }
                double dueTime = (double)sent / welcome.Fps;
                if (sent < total && connection.Now - start >= dueTime && outstanding.Count < maxOutstanding)
                {
                    var control = script.At(dueTime);
                    long seq = connection.SendControl(control);
                    if (seq >= 0)
                    {
                        outstanding[seq] = control.Frames ?? 1;
                        sent++;
                    }
                    continue;
                }
                Thread.Sleep(1);
            }
            double wallSeconds = connection.Now - start;
            connection.StopRecording();

            foreach (var skill in welcome.Skills)
            {
                if (!checker.SkillsPlayed.Contains(skill)) checker.Fail("skill \"" + skill + "\" never played");
            }
            if (connection.ProtocolErrors > 0) checker.Fail(connection.ProtocolErrors + " server messages could not be read: " + connection.LastProblem);
            if (connection.Reconnects > 0) checker.Fail("the connection was lost and re-opened " + connection.Reconnects + " times");
            Report(connection, checker, sent, wallSeconds);
            return checker.FailureCount == 0 ? 0 : 1;
        }

        /// <summary>Records the session; the recording's first event resets the player, so frame numbers start again.</summary>
        static bool StartRecording(ServerConnection connection, Options options, Welcome welcome, FrameChecker checker)
        {
            var assertions = MsgValue.Map().Add("finite", true).Add("min_height_m", options.MinHeight)
                .Add("skills_played", MsgValue.Strings(welcome.Skills)).Build();
            var name = Path.GetFileNameWithoutExtension(options.RecordPath);
            if (!connection.StartRecording(new StreamWriter(options.RecordPath, false, new UTF8Encoding(false)), name, assertions))
            {
                Console.Error.WriteLine("smgdiff-headless: error: could not start recording: " + connection.LastProblem);
                return false;
            }
            checker.Restart();
            return true;
        }

        static void Receive(ServerConnection connection, FrameChecker checker, Dictionary<long, int> outstanding)
        {
            while (connection.TryReceive(out var message))
            {
                if (message is Frames frames && outstanding.TryGetValue(frames.Seq, out var requested))
                {
                    outstanding.Remove(frames.Seq);
                    checker.Check(frames, requested);
                }
                else if (message is ServerError error)
                {
                    checker.Fail("the server answered seq " + (error.Seq.HasValue ? error.Seq.Value.ToString(CultureInfo.InvariantCulture) : "?") + " with " + error);
                    if (error.Seq.HasValue) outstanding.Remove(error.Seq.Value);
                }
                else if (message is Welcome)
                {
                    checker.Fail("a new session began in the middle of play");
                    checker.Restart();
                }
            }
        }

        static void Report(ServerConnection connection, FrameChecker checker, int controls, double wallSeconds)
        {
            Console.WriteLine(string.Format(CultureInfo.InvariantCulture,
                "played {0} frames from {1} controls in {2:0.0} s; {3} generation seams; skills played: {4}",
                checker.FramesChecked, controls, wallSeconds, checker.Seams, string.Join(", ", checker.SkillsPlayed)));
            Console.WriteLine(string.Format(CultureInfo.InvariantCulture, "lowest joint {0:0.000} m, lowest ball bottom {1:0.000} m",
                checker.LowestJoint, checker.LowestBallBottom));
            Console.WriteLine(connection.Latency.Report());
            if (checker.FailureCount == 0)
            {
                Console.WriteLine("checks: all passed");
                return;
            }
            Console.WriteLine("checks: FAILED, " + checker.FailureCount + " failures" +
                              (checker.FailureCount > checker.Failures.Count ? " (the first " + checker.Failures.Count + " below)" : ""));
            foreach (var failure in checker.Failures) Console.WriteLine("  " + failure);
        }
    }
}
