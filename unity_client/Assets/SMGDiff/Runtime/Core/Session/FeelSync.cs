using SMGDiff.Core.Control;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Core.Session
{
    /// <summary>
    /// Keeps a designer's ControlFeel and the server's in step: remembers the feel the server
    /// last confirmed (welcome, configured) and turns an edited feel into the `config.feel` that
    /// brings the server to it. Sending the same change twice is harmless (config is idempotent),
    /// so nothing waits for replies and a slider dragged over many frames sends as it goes.
    /// </summary>
    public sealed class FeelSync
    {
        /// <summary>The server's feel as it last said it.</summary>
        public ControlFeel Confirmed { get; } = new ControlFeel();

        /// <summary>The server's words for the last change it refused (bad_config); null after an accepted one.</summary>
        public string Refusal { get; private set; }

        /// <summary>Replies to config that came back accepted.</summary>
        public int Accepted { get; private set; }

        public void Receive(Message message)
        {
            if (message is Welcome welcome) Confirmed.ReadFrom(welcome.Feel);
            else if (message is Configured configured)
            {
                Confirmed.ReadFrom(configured.Feel);
                Refusal = null;
                Accepted++;
            }
            else if (message is ServerError error && error.Code == ErrorCodes.BadConfig) Refusal = error.Text;
        }

        /// <summary>The `config.feel` that makes the server's feel `edited`, or null when they agree.</summary>
        public MsgValue ChangesFor(ControlFeel edited)
        {
            MsgValue changes = edited.ChangesFrom(Confirmed);
            return changes.Entries.Count > 0 ? changes : null;
        }
    }
}
