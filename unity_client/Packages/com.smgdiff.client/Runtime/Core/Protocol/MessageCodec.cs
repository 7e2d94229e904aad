using System;
using System.Collections.Generic;

namespace SMGDiff.Core.Protocol
{
    /// <summary>Messages to msgpack bytes and back, by their "type".</summary>
    public static class MessageCodec
    {
        static readonly Dictionary<string, Func<MsgValue, Message>> Parsers = new Dictionary<string, Func<MsgValue, Message>>
        {
            { Hello.TypeName, Hello.FromValue },
            { ControlMessage.TypeName, ControlMessage.FromValue },
            { Config.TypeName, Config.FromValue },
            { Reset.TypeName, Reset.FromValue },
            { Ping.TypeName, Ping.FromValue },
            { Bye.TypeName, value => new Bye() },
            { Welcome.TypeName, Welcome.FromValue },
            { Frames.TypeName, Frames.FromValue },
            { Configured.TypeName, Configured.FromValue },
            { Ready.TypeName, Ready.FromValue },
            { Pong.TypeName, Pong.FromValue },
            { ServerError.TypeName, ServerError.FromValue },
        };

        public static byte[] Encode(Message message) { return MsgPackWriter.Encode(message.ToValue()); }

        public static Message Decode(byte[] bytes) { return FromValue(MsgPackReader.Decode(bytes)); }

        /// <summary>The typed message of a decoded map; an <see cref="UnknownMessage"/> for a type this client does not know.</summary>
        public static Message FromValue(MsgValue value)
        {
            if (value.Kind != MsgKind.Map) throw new ProtocolException("a message must be a msgpack map, got " + value.Kind.ToString().ToLowerInvariant());
            var type = new MessageFields(value, "message").String("type");
            return Parsers.TryGetValue(type, out var parse) ? parse(value) : new UnknownMessage(type, value);
        }
    }
}
