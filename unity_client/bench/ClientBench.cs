using System;
using System.Diagnostics;
using System.Globalization;
using SMGDiff.Core.Net;

namespace SMGDiff.Bench
{
    /// <summary>
    /// `build.sh bench`: what the client's per-frame work costs on this machine, printed (tests
    /// check behaviour, never time). Now: the HUD's latency summaries with a full window, the
    /// figure the HUD asks for every frame (issue 27: it must stay far below a frame's budget).
    /// </summary>
    static class ClientBench
    {
        const int Summaries = 200000;

        static int Main()
        {
            var tracker = new LatencyTracker();
            var random = new Random(1);
            for (int i = 0; i < 2 * LatencyTracker.Window; i++)
                tracker.AddControlReply(0.0, (20 + random.NextDouble() * 80) / 1000.0, 5.0, 3.0 + random.NextDouble());
            double sink = tracker.RoundTrip.P99;
            var clock = Stopwatch.StartNew();
            long before = GC.GetAllocatedBytesForCurrentThread();
            for (int i = 0; i < Summaries; i++) sink += tracker.RoundTrip.P50 + tracker.ModelTime.P99;
            long allocated = GC.GetAllocatedBytesForCurrentThread() - before;
            double perPair = clock.Elapsed.TotalMilliseconds / Summaries;

            var adds = Stopwatch.StartNew();
            for (int i = 0; i < Summaries; i++) tracker.AddPingReply(0.0, (20 + random.NextDouble() * 80) / 1000.0);
            double perAdd = adds.Elapsed.TotalMilliseconds / Summaries;

            Console.WriteLine(string.Format(CultureInfo.InvariantCulture,
                "HUD latency summary, full window of {0} samples: {1:0.0000} ms per frame (round trip + model), {2} bytes allocated over {3} frames",
                LatencyTracker.Window, perPair, allocated, Summaries));
            Console.WriteLine(string.Format(CultureInfo.InvariantCulture,
                "adding a sample to a full window (reader thread): {0:0.0000} ms", perAdd));
            return sink > 0 ? 0 : 1;
        }
    }
}
