using System;
using System.Diagnostics;
using System.Net;
using System.Net.Sockets;
using System.Text;
using System.Threading;
using NUnit.Framework;

namespace SMGDiff.Tests
{
    /// <summary>
    /// A real `smgdiff serve` in its own process, on ports of the test's choosing, so a test can
    /// stop it (as a crash: killed) and start it again on the same ports.
    /// </summary>
    sealed class ServerProcess : IDisposable
    {
        const int StartupSeconds = 180;   // importing torch and loading the model, on a busy 2-core machine

        readonly Process process;
        readonly StringBuilder output = new StringBuilder();

        public int TcpPort { get; }
        public int ZmqPort { get; }

        public ServerProcess(int zmqPort, int tcpPort)
        {
            ZmqPort = zmqPort;
            TcpPort = tcpPort;
            var start = new ProcessStartInfo(RepositoryPaths.ServerCommand,
                "serve --model \"" + RepositoryPaths.Model + "\" --port " + zmqPort + " --tcp-port " + tcpPort)
            {
                UseShellExecute = false, RedirectStandardOutput = true, RedirectStandardError = true, CreateNoWindow = true,
            };
            // One torch thread: the machine is shared, and the tests need no speed.
            start.EnvironmentVariables["OMP_NUM_THREADS"] = "1";
            process = new Process { StartInfo = start };
            process.OutputDataReceived += (sender, line) => Append(line.Data);
            process.ErrorDataReceived += (sender, line) => Append(line.Data);
            process.Start();
            process.BeginOutputReadLine();
            process.BeginErrorReadLine();
            WaitUntilListening();
        }

        public static int FreePort()
        {
            var probe = new TcpListener(IPAddress.Loopback, 0);
            probe.Start();
            int port = ((IPEndPoint)probe.LocalEndpoint).Port;
            probe.Stop();
            return port;
        }

        public string Output { get { lock (output) return output.ToString(); } }

        void Append(string line)
        {
            if (line == null) return;
            lock (output) output.AppendLine(line);
        }

        void WaitUntilListening()
        {
            var clock = Stopwatch.StartNew();
            while (clock.Elapsed.TotalSeconds < StartupSeconds)
            {
                if (process.HasExited) Assert.Fail("smgdiff serve exited with " + process.ExitCode + ":\n" + Output);
                try
                {
                    using (var probe = new TcpClient())
                    {
                        probe.Connect(IPAddress.Loopback, TcpPort);
                        return;
                    }
                }
                catch (SocketException)
                {
                    Thread.Sleep(100);
                }
            }
            Assert.Fail("smgdiff serve did not listen on TCP port " + TcpPort + " within " + StartupSeconds + " s:\n" + Output);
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
