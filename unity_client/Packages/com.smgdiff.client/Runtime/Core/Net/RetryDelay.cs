using System;

namespace SMGDiff.Core.Net
{
    /// <summary>
    /// Exponential backoff for reconnecting: each failed try doubles the wait up to a cap, and a
    /// random factor in [0.5, 1] spreads clients that lost the same server so they do not all
    /// come back at the same instant.
    /// </summary>
    public sealed class RetryDelay
    {
        readonly double initialSeconds, maxSeconds;
        readonly Random random;
        double nextSeconds;

        public RetryDelay(double initialSeconds, double maxSeconds, int seed)
        {
            if (initialSeconds <= 0 || maxSeconds < initialSeconds) throw new ArgumentOutOfRangeException(nameof(maxSeconds), "need 0 < initial <= max");
            this.initialSeconds = initialSeconds;
            this.maxSeconds = maxSeconds;
            random = new Random(seed);
            nextSeconds = initialSeconds;
        }

        /// <summary>The wait before the next try, in seconds; the one after it is twice as long (up to the cap).</summary>
        public double Next()
        {
            double wait = nextSeconds * (0.5 + 0.5 * random.NextDouble());
            nextSeconds = Math.Min(maxSeconds, nextSeconds * 2);
            return wait;
        }

        /// <summary>After a connection worked: the next loss retries quickly again.</summary>
        public void Reset() { nextSeconds = initialSeconds; }
    }
}
