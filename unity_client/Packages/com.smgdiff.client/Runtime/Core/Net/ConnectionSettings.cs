using SMGDiff.Core.Protocol;

namespace SMGDiff.Core.Net
{
    public enum ConnectionState
    {
        /// <summary>Start() not called yet.</summary>
        NotStarted,
        /// <summary>Opening the TCP connection.</summary>
        Connecting,
        /// <summary>hello sent, waiting for welcome.</summary>
        Handshaking,
        /// <summary>In a session: sends go out, frames come in.</summary>
        Connected,
        /// <summary>Lost or refused; trying again after a backoff delay.</summary>
        WaitingToRetry,
        /// <summary>Given up for good: the server refused hello (a different protocol major, a wrong token, a feel it does not accept); see LastProblem.</summary>
        Failed,
        /// <summary>Closed by the caller.</summary>
        Closed,
    }

    /// <summary>Where to connect and how patient to be. The defaults suit a local `smgdiff serve`.</summary>
    public sealed class ConnectionSettings
    {
        public string Host = "127.0.0.1";
        /// <summary>The server's plain TCP port (`smgdiff serve --tcp-port`).</summary>
        public int Port = 5556;
        /// <summary>Name and version for the server's log (at most 128 bytes).</summary>
        public string Client = "smgdiff-client 0.1.0";
        /// <summary>The server's shared token; needed only when the server is bound off loopback.</summary>
        public string Token;
        public long Seed;
        /// <summary>ControlFeel changes to start the session with (a map, or null).</summary>
        public MsgValue Feel;

        /// <summary>A ping goes out after this long without sending anything (the server drops idle sessions).</summary>
        public double KeepaliveSeconds = 1.0;
        /// <summary>Nothing received for this long in a session: the link is dead, reconnect.</summary>
        public double SilenceTimeoutSeconds = 10.0;
        public double ConnectTimeoutSeconds = 3.0;
        public double HandshakeTimeoutSeconds = 10.0;
        /// <summary>The first reconnect waits about this long; each failure doubles it up to RetryMaxSeconds.</summary>
        public double RetryInitialSeconds = 0.25;
        public double RetryMaxSeconds = 8.0;
        /// <summary>False: a lost connection is the end (state Failed).</summary>
        public bool Reconnect = true;
        /// <summary>The largest server message accepted; a bigger length prefix means a broken stream.</summary>
        public int MaxIncomingMessageBytes = 64 << 20;
    }
}
