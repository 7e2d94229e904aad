using System;

namespace SMGDiff.Core.Control
{
    /// <summary>
    /// Marks a ControlFeel field with its name on the wire. Its type, range, unit and help are the
    /// server's to say (FeelSchema), so they are not repeated here.
    /// </summary>
    [AttributeUsage(AttributeTargets.Field)]
    public sealed class FeelFieldAttribute : Attribute
    {
        public FeelFieldAttribute(string wireName) { WireName = wireName; }

        public string WireName { get; }
    }
}
