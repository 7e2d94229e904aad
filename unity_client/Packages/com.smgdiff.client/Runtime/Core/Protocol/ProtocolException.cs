using System;

namespace SMGDiff.Core.Protocol
{
    /// <summary>Bytes or a message that break PROTOCOL.md: bad msgpack, framing, a missing or mistyped field.</summary>
    public sealed class ProtocolException : Exception
    {
        public ProtocolException(string message) : base(message) { }
        public ProtocolException(string message, Exception inner) : base(message, inner) { }
    }
}
