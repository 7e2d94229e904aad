using System.Collections.Generic;
using SMGDiff.Core.Control;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Core.Session
{
    /// <summary>
    /// Keeps a designer's ControlFeel and the server's in step: remembers the feel the server
    /// last confirmed (welcome, configured) and turns an edited feel into the `config.feel` that
    /// brings the server to it. Sending the same change twice is harmless (config is idempotent),
    /// so nothing waits for replies and a slider dragged over many frames sends as it goes.
    /// Whatever goes out is first made acceptable to the server's schema (FeelSchema.Conform), so
    /// a preset with a field the server lacks or a value out of its range is adjusted, and said so
    /// in Notes, instead of refused.
    /// </summary>
    public sealed class FeelSync
    {
        /// <summary>The server's feel as it last said it.</summary>
        public ControlFeel Confirmed { get; } = new ControlFeel();

        /// <summary>
        /// The schema changes are checked against: the server's from its welcome; the built-in one
        /// before a welcome; and with a 1.0 server, which sends none, the built-in one less the
        /// fields newer than the server (FeelSchema.AsOf), which it would refuse.
        /// </summary>
        public FeelSchema Schema { get; private set; } = FeelSchema.Builtin;

        /// <summary>What the last conformed feel had to change (clamped values, fields left out); empty when nothing.</summary>
        public IReadOnlyList<string> Notes => notes;

        /// <summary>The server's words for the last change it refused (bad_config); null after an accepted one.</summary>
        public string Refusal { get; private set; }

        /// <summary>Replies to config that came back accepted.</summary>
        public int Accepted { get; private set; }

        List<string> notes = new List<string>();

        public void Receive(Message message)
        {
            if (message is Welcome welcome)
            {
                Schema = SchemaOf(welcome);
                Confirmed.ReadFrom(welcome.Feel);
            }
            else if (message is Configured configured)
            {
                Confirmed.ReadFrom(configured.Feel);
                Refusal = null;
                Accepted++;
            }
            else if (message is ServerError error && error.Code == ErrorCodes.BadConfig) Refusal = error.Text;
        }

        /// <summary>The preset as `hello.feel`: every field, conformed to the current schema.</summary>
        public MsgValue HelloFeel(ControlFeel preset) => Conformed(preset.ToValue());

        /// <summary>The `config.feel` that makes the server's feel `edited`, or null when they agree.</summary>
        public MsgValue ChangesFor(ControlFeel edited)
        {
            MsgValue changes = Conformed(edited.ChangesFrom(Confirmed));
            return changes.Entries.Count > 0 ? changes : null;
        }

        FeelSchema SchemaOf(Welcome welcome)
        {
            if (welcome.FeelSchema == null) return FeelSchema.Builtin.AsOf(welcome.Version);
            try
            {
                return FeelSchema.FromValue(welcome.FeelSchema);
            }
            catch (ProtocolException error)
            {
                // A schema this client cannot read must not stop play: the built-in one still checks.
                notes = new List<string> { "the server's feel schema could not be read (" + error.Message + "); using the built-in one" };
                return FeelSchema.Builtin.AsOf(welcome.Version);
            }
        }

        MsgValue Conformed(MsgValue feel)
        {
            var found = new List<string>();
            MsgValue conformed = Schema.Conform(feel, found);
            notes = found;
            return conformed;
        }
    }
}
