using System;
using System.Collections.Generic;

namespace SMGDiff.Core.Protocol
{
    /// <summary>
    /// The plain TCP framing of PROTOCOL.md section 2: each message is a 4-byte little-endian
    /// length N (N > 0) and then N bytes of msgpack.
    /// </summary>
    public static class Framing
    {
        public const int HeaderBytes = 4;

        /// <summary>The length prefix and the message, ready for the socket.</summary>
        public static byte[] Frame(byte[] message)
        {
            if (message.Length == 0) throw new ArgumentException("an empty message cannot be framed (N = 0 is not valid)");
            var framed = new byte[HeaderBytes + message.Length];
            uint length = (uint)message.Length;
            for (int i = 0; i < HeaderBytes; i++) framed[i] = (byte)(length >> (8 * i));
            Buffer.BlockCopy(message, 0, framed, HeaderBytes, message.Length);
            return framed;
        }
    }

    /// <summary>
    /// Cuts a TCP byte stream back into messages, whatever the reads look like: a message split
    /// across reads, or several in one. A length of 0 or over the limit means the stream cannot
    /// be trusted any more, so it throws and stays broken.
    /// </summary>
    public sealed class FrameReader
    {
        readonly int maxMessageBytes;
        byte[] buffer = new byte[4096];
        int start, end;
        string broken;

        public FrameReader(int maxMessageBytes)
        {
            if (maxMessageBytes <= 0) throw new ArgumentOutOfRangeException(nameof(maxMessageBytes));
            this.maxMessageBytes = maxMessageBytes;
        }

        /// <summary>Bytes received but not yet handed out as a message.</summary>
        public int Pending => end - start;

        /// <summary>Adds received bytes and returns every message they complete, in order.</summary>
        public List<byte[]> Append(byte[] data, int offset, int count)
        {
            if (broken != null) throw new ProtocolException(broken);
            Store(data, offset, count);
            var messages = new List<byte[]>();
            while (end - start >= Framing.HeaderBytes)
            {
                uint length = (uint)(buffer[start] | buffer[start + 1] << 8 | buffer[start + 2] << 16 | buffer[start + 3] << 24);
                if (length == 0 || length > maxMessageBytes)
                {
                    broken = length == 0
                        ? "a TCP frame has length 0, which is not a valid message"
                        : "a TCP frame of " + length + " bytes is over the limit of " + maxMessageBytes;
                    throw new ProtocolException(broken);
                }
                if (end - start - Framing.HeaderBytes < length) break;
                var message = new byte[length];
                Buffer.BlockCopy(buffer, start + Framing.HeaderBytes, message, 0, (int)length);
                start += Framing.HeaderBytes + (int)length;
                messages.Add(message);
            }
            if (start == end) start = end = 0;
            return messages;
        }

        void Store(byte[] data, int offset, int count)
        {
            if (count > buffer.Length - end)
            {
                // Move the unread bytes to the front, and grow only when they and the new ones do not fit.
                int pending = end - start;
                var target = pending + count > buffer.Length ? new byte[Math.Max(buffer.Length * 2, pending + count)] : buffer;
                Buffer.BlockCopy(buffer, start, target, 0, pending);
                buffer = target;
                start = 0;
                end = pending;
            }
            Buffer.BlockCopy(data, offset, buffer, end, count);
            end += count;
        }
    }
}
