using System;
using System.Collections.Generic;
using System.Net;
using System.Net.Sockets;
using System.Threading;

namespace SMGDiff.Tests
{
    /// <summary>
    /// A TCP relay between a client and a real server, for network blips: every connection to
    /// `Port` is passed on to the target byte for byte, and `DropAll` cuts the connections open now
    /// (both sides see a reset, as when a network goes away) while the relay keeps accepting new ones.
    /// </summary>
    sealed class TcpRelay : IDisposable
    {
        readonly TcpListener listener = new TcpListener(IPAddress.Loopback, 0);
        readonly int targetPort;
        readonly List<Socket> open = new List<Socket>();
        readonly Thread acceptor;
        volatile bool stopped;

        public int Port { get; }
        /// <summary>Connections accepted so far.</summary>
        public int Accepted { get { lock (open) return accepted; } }
        int accepted;

        public TcpRelay(int targetPort)
        {
            this.targetPort = targetPort;
            listener.Start();
            Port = ((IPEndPoint)listener.LocalEndpoint).Port;
            acceptor = new Thread(Accept) { IsBackground = true, Name = "tcp-relay" };
            acceptor.Start();
        }

        void Accept()
        {
            while (!stopped)
            {
                Socket client;
                try { client = listener.AcceptSocket(); }
                catch (Exception error) when (error is SocketException || error is ObjectDisposedException || error is InvalidOperationException) { return; }
                var server = new Socket(AddressFamily.InterNetwork, SocketType.Stream, ProtocolType.Tcp) { NoDelay = true };
                client.NoDelay = true;
                try { server.Connect(IPAddress.Loopback, targetPort); }
                catch (SocketException) { client.Close(); server.Close(); continue; }
                lock (open)
                {
                    open.Add(client);
                    open.Add(server);
                    accepted++;
                }
                Pump(client, server);
                Pump(server, client);
            }
        }

        static void Pump(Socket from, Socket to)
        {
            var thread = new Thread(() =>
            {
                var buffer = new byte[65536];
                try
                {
                    int count;
                    while ((count = from.Receive(buffer)) > 0) to.Send(buffer, count, SocketFlags.None);
                    to.Shutdown(SocketShutdown.Send);
                }
                catch (Exception error) when (error is SocketException || error is ObjectDisposedException) { }
            }) { IsBackground = true, Name = "tcp-relay-pump" };
            thread.Start();
        }

        /// <summary>Cuts every connection open now; later connections are relayed again.</summary>
        public void DropAll()
        {
            lock (open)
            {
                foreach (var socket in open)
                {
                    // Linger 0: the close sends a reset instead of a polite FIN, like a lost network.
                    try { socket.LingerState = new LingerOption(true, 0); } catch (Exception error) when (error is SocketException || error is ObjectDisposedException) { }
                    socket.Close();
                }
                open.Clear();
            }
        }

        public void Dispose()
        {
            stopped = true;
            listener.Stop();
            DropAll();
            acceptor.Join(TimeSpan.FromSeconds(5));
        }
    }
}
