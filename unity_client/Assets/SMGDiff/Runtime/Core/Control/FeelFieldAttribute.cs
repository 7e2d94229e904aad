using System;

namespace SMGDiff.Core.Control
{
    /// <summary>
    /// Marks a ControlFeel field with its name on the wire, a designer-facing description and the
    /// slider range the inspector offers. The range is a hint for tuning; the server validates.
    /// </summary>
    [AttributeUsage(AttributeTargets.Field)]
    public sealed class FeelFieldAttribute : Attribute
    {
        public FeelFieldAttribute(string wireName, string description)
        {
            WireName = wireName;
            Description = description;
        }

        public string WireName { get; }
        public string Description { get; }
        public double Min { get; set; }
        public double Max { get; set; }

        /// <summary>For a string field: the values the server accepts.</summary>
        public string[] Options { get; set; }
    }
}
