using System;
using System.Globalization;

namespace SMGDiff.Headless
{
    /// <summary>The command line; Parse throws ArgumentException with a message for the user.</summary>
    sealed class Options
    {
        public const string Usage =
            "usage: smgdiff-headless [--host H] [--port P] [--seconds S] [--seed N] [--record FILE] [--min-height M]\n" +
            "  Connects to `smgdiff serve` over plain TCP, plays every skill of the server's welcome\n" +
            "  with scripted input for S seconds at the server's fps, checks every frame and prints a\n" +
            "  latency report. Exit status: 0 all checks passed, 1 a check failed, 2 usage or no connection.\n" +
            "  --host H          server address (default 127.0.0.1)\n" +
            "  --port P          the server's TCP port, `smgdiff serve --tcp-port` (default 5556)\n" +
            "  --seconds S       how long to play, in seconds of frames (default 10)\n" +
            "  --seed N          the session's seed (default 0)\n" +
            "  --record FILE     write the session as a recording that `smgdiff replay FILE` plays again\n" +
            "  --min-height M    lowest allowed joint height and ball bottom, metres (default -0.05)";

        public string Host = "127.0.0.1";
        public int Port = 5556;
        public double Seconds = 10;
        public long Seed;
        public string RecordPath;
        public double MinHeight = -0.05;

        public static Options Parse(string[] args)
        {
            var options = new Options();
            for (int i = 0; i < args.Length; i++)
            {
                string name = args[i];
                if (name == "--help" || name == "-h") throw new ArgumentException("");
                if (i + 1 >= args.Length) throw new ArgumentException(name + " needs a value");
                string value = args[++i];
                switch (name)
                {
                    case "--host": options.Host = value; break;
                    case "--port": options.Port = (int)Integer(name, value, 1, 65535); break;
                    case "--seconds": options.Seconds = Number(name, value, 0.1, 3600); break;
                    case "--seed": options.Seed = Integer(name, value, 0, long.MaxValue); break;
                    case "--record": options.RecordPath = value; break;
                    case "--min-height": options.MinHeight = Number(name, value, -10, 10); break;
                    default: throw new ArgumentException("unknown option " + name);
                }
            }
            return options;
        }

        static double Number(string name, string text, double lowest, double highest)
        {
            if (!double.TryParse(text, NumberStyles.Float, CultureInfo.InvariantCulture, out var value) || value < lowest || value > highest)
            {
                throw new ArgumentException(name + " must be a number in " + lowest + " .. " + highest + ", got \"" + text + "\"");
            }
            return value;
        }

        static long Integer(string name, string text, long lowest, long highest)
        {
            if (!long.TryParse(text, NumberStyles.None, CultureInfo.InvariantCulture, out var value) || value < lowest || value > highest)
            {
                throw new ArgumentException(name + " must be an integer in " + lowest + " .. " + highest + ", got \"" + text + "\"");
            }
            return value;
        }
    }
}
