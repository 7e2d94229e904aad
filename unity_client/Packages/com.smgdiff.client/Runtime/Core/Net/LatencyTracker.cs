using System;
using System.Globalization;

namespace SMGDiff.Core.Net
{
    /// <summary>p50 / p99 / max of one series of samples, in milliseconds.</summary>
    public struct LatencySummary
    {
        public int Count;
        public double P50, P99, Max;

        public override string ToString()
        {
            if (Count == 0) return "no samples";
            return string.Format(CultureInfo.InvariantCulture, "p50 {0:0.0} ms, p99 {1:0.0} ms, max {2:0.0} ms ({3} samples)", P50, P99, Max, Count);
        }
    }

    /// <summary>
    /// Latency figures of a connection, written by the connection's reader thread and read by
    /// anyone (a HUD, the headless report): round trip of controls (from the echoed
    /// control.time) and pings, the server's tick time and its model time. Each series keeps its
    /// newest <see cref="Window"/> samples, so the figures follow what the player feels now.
    /// </summary>
    public sealed class LatencyTracker
    {
        public const int Window = 4096;

        readonly object gate = new object();
        readonly Series roundTrip = new Series(), pingRoundTrip = new Series(), serverTick = new Series(), modelTime = new Series();

        /// <summary>A control's round trip: the reply arrived at `nowSeconds`, the control was read at `sentSeconds`.</summary>
        public void AddControlReply(double sentSeconds, double nowSeconds, double tickMs, double modelMs)
        {
            lock (gate)
            {
                roundTrip.Add((nowSeconds - sentSeconds) * 1000.0);
                serverTick.Add(tickMs);
                // Most replies hand out frames of an earlier generation (model_ms 0); the model's
                // time is the time of the replies that ran one.
                if (modelMs > 0) modelTime.Add(modelMs);
            }
        }

        public void AddPingReply(double sentSeconds, double nowSeconds)
        {
            lock (gate) pingRoundTrip.Add((nowSeconds - sentSeconds) * 1000.0);
        }

        public LatencySummary RoundTrip { get { lock (gate) return roundTrip.Summary(); } }
        public LatencySummary PingRoundTrip { get { lock (gate) return pingRoundTrip.Summary(); } }
        public LatencySummary ServerTick { get { lock (gate) return serverTick.Summary(); } }
        public LatencySummary ModelTime { get { lock (gate) return modelTime.Summary(); } }

        /// <summary>A few lines for a console or a log.</summary>
        public string Report()
        {
            return "control round trip: " + RoundTrip + "\n" +
                   "ping round trip:    " + PingRoundTrip + "\n" +
                   "server tick:        " + ServerTick + "\n" +
                   "model time:         " + ModelTime + " (replies that ran a generation)";
        }

        /// <summary>Nearest-rank percentile of sorted values (as `smgdiff bench` computes it).</summary>
        public static double Percentile(double[] sorted, int count, double fraction)
        {
            int rank = (int)Math.Round(fraction * count, MidpointRounding.ToEven) - 1;
            return sorted[Math.Min(count - 1, Math.Max(0, rank))];
        }

        /// <summary>
        /// The newest Window samples, kept both in arrival order (to know which one leaves) and
        /// sorted (so a summary is three array reads): Add moves at most Window values within one
        /// array, and Summary neither sorts nor allocates, so a HUD may ask every frame while the
        /// reader thread waits on the lock for no more than a read.
        /// </summary>
        sealed class Series
        {
            readonly double[] arrival = new double[Window];
            readonly double[] sorted = new double[Window];
            int next, count;

            public void Add(double sample)
            {
                if (count == Window) Remove(arrival[next]);
                arrival[next] = sample;
                next = (next + 1) % Window;
                Insert(sample);
            }

            void Remove(double sample)
            {
                int at = Array.BinarySearch(sorted, 0, count, sample);
                Array.Copy(sorted, at + 1, sorted, at, count - at - 1);
                count--;
            }

            void Insert(double sample)
            {
                int at = Array.BinarySearch(sorted, 0, count, sample);
                if (at < 0) at = ~at;
                Array.Copy(sorted, at, sorted, at + 1, count - at);
                sorted[at] = sample;
                count++;
            }

            public LatencySummary Summary()
            {
                var summary = new LatencySummary { Count = count };
                if (count == 0) return summary;
                summary.P50 = Percentile(sorted, count, 0.50);
                summary.P99 = Percentile(sorted, count, 0.99);
                summary.Max = sorted[count - 1];
                return summary;
            }
        }
    }
}
