using System.Globalization;

namespace SMGDiff.Core.Protocol
{
    /// <summary>"MAJOR.MINOR": peers with the same major talk; a minor only adds optional things.</summary>
    public static class ProtocolVersion
    {
        public const string Current = "1.2";   // 1.2: control.new_ball, frames.new_balls, welcome.skill_table

        /// <summary>The oldest version of this major: what every server this client talks to reads.</summary>
        public const string Oldest = "1.0";

        /// <summary>The major number of "MAJOR.MINOR", or -1 when `version` is not of that form.</summary>
        public static int Major(string version)
        {
            if (version == null) return -1;
            var parts = version.Split('.');
            if (parts.Length != 2 || !IsNumber(parts[1])) return -1;
            return IsNumber(parts[0]) ? int.Parse(parts[0], CultureInfo.InvariantCulture) : -1;
        }

        public static bool IsCompatible(string version) { return Major(version) >= 0 && Major(version) == Major(Current); }

        /// <summary>The minor number of "MAJOR.MINOR", or -1 when `version` is not of that form.</summary>
        public static int Minor(string version)
        {
            return Major(version) < 0 ? -1 : int.Parse(version.Split('.')[1], CultureInfo.InvariantCulture);
        }

        /// <summary>
        /// Whether a peer speaking `version` has what `since` added: the same major, and a minor
        /// at least as new. False when either is not "MAJOR.MINOR".
        /// </summary>
        public static bool Has(string version, string since)
        {
            return Major(version) >= 0 && Major(version) == Major(since) && Minor(version) >= Minor(since);
        }

        static bool IsNumber(string text)
        {
            if (text.Length == 0 || text.Length > 9) return false;
            foreach (var c in text) if (c < '0' || c > '9') return false;
            return true;
        }
    }
}
