using System;
using System.Diagnostics;
using System.Text;
using System.Text.RegularExpressions;
using System.Threading;
using NUnit.Framework;

namespace SMGDiff.Tests
{
    /// <summary>
    /// A real `smgdiff serve` in its own process. Ports 0 let the server pick free ones (read
    /// from its log); a test can stop it (killed, as in a crash) and start it again on the same ports.
    /// </summary>
    sealed class ServerProcess : IDisposable
    {
        const int StartupSeconds = 180;   // importing torch and loading the model, on a busy 2-core machine
        static readonly Regex Ready = new Regex(@"serving on zeromq port (\d+) and tcp port (\d+)");

        readonly Process process;
        readonly StringBuilder output = new StringBuilder();

        public int TcpPort { get; private set; }
        public int ZmqPort { get; private set; }

        public ServerProcess(int zmqPort = 0, int tcpPort = 0)
        {
            var start = new ProcessStartInfo(RepositoryPaths.ServerCommand,
                "serve --model \"" + RepositoryPaths.Model + "\" --port " + zmqPort + " --tcp-port " + tcpPort +
                " --workers 1")
            {
                UseShellExecute = false, RedirectStandardOutput = true, RedirectStandardError = true, CreateNoWindow = true,
            };
            // One process and one torch thread: the machine is shared, the tests need no speed, and
            // Dispose kills the server as a crash would, which would leave worker processes behind.
            start.EnvironmentVariables["OMP_NUM_THREADS"] = "1";
            process = new Process { StartInfo = start };
            process.OutputDataReceived += (sender, line) => Append(line.Data);
            process.ErrorDataReceived += (sender, line) => Append(line.Data);
            process.Start();
            process.BeginOutputReadLine();
            process.BeginErrorReadLine();
            WaitUntilServing();
        }

        public string Output { get { lock (output) return output.ToString(); } }

        void Append(string line)
        {
            if (line == null) return;
            lock (output) output.AppendLine(line);
        }

        void WaitUntilServing()
        {
            var clock = Stopwatch.StartNew();
            while (clock.Elapsed.TotalSeconds < StartupSeconds)
            {
                var serving = Ready.Match(Output);
                if (serving.Success)
                {
                    ZmqPort = int.Parse(serving.Groups[1].Value);
                    TcpPort = int.Parse(serving.Groups[2].Value);
                    return;
                }
                if (process.HasExited) Assert.Fail("smgdiff serve exited with " + process.ExitCode + ":\n" + Output);
                Thread.Sleep(100);
            }
            Assert.Fail("smgdiff serve did not start within " + StartupSeconds + " s:\n" + Output);
        }

        /// <summary>Kills the server (no goodbye to its clients, as in a crash) and waits until it is gone.</summary>
        public void Dispose()
        {
            if (!process.HasExited)
            {
                process.Kill();
                process.WaitForExit(10000);
            }
            process.Dispose();
        }
    }
}
