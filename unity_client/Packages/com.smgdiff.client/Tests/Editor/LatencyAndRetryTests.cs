using System.Linq;
using NUnit.Framework;
using SMGDiff.Core.Net;

namespace SMGDiff.Tests
{
    [TestFixture]
    public class LatencyAndRetryTests
    {
        [Test]
        public void PercentilesAreNearestRank()
        {
            var tracker = new LatencyTracker();
            for (int ms = 1; ms <= 100; ms++) tracker.AddControlReply(0.0, ms / 1000.0, ms, ms % 2 == 0 ? ms : 0);
            var roundTrip = tracker.RoundTrip;
            Assert.AreEqual(100, roundTrip.Count);
            Assert.AreEqual(50.0, roundTrip.P50, 1e-9);
            Assert.AreEqual(99.0, roundTrip.P99, 1e-9);
            Assert.AreEqual(100.0, roundTrip.Max, 1e-9);
            Assert.AreEqual(50, tracker.ModelTime.Count, "replies without a generation have no model time");
            Assert.AreEqual(0, tracker.PingRoundTrip.Count);
            StringAssert.Contains("p99 99.0 ms", tracker.Report());
        }

        [Test]
        public void OnlyTheNewestWindowCounts()
        {
            var tracker = new LatencyTracker();
            for (int i = 0; i < LatencyTracker.Window; i++) tracker.AddPingReply(0, 1.0);
            for (int i = 0; i < LatencyTracker.Window; i++) tracker.AddPingReply(0, 0.002);
            Assert.AreEqual(LatencyTracker.Window, tracker.PingRoundTrip.Count);
            Assert.AreEqual(2.0, tracker.PingRoundTrip.Max, 1e-9);
        }

        [Test]
        public void TheSummaryFollowsTheWindowAsSamplesComeAndGo()
        {
            var tracker = new LatencyTracker();
            var random = new System.Random(3);
            var all = new System.Collections.Generic.List<double>();
            for (int i = 0; i < 3 * LatencyTracker.Window + 17; i++)
            {
                // Whole milliseconds repeat, so removing one of several equal samples is exercised.
                double ms = i % 3 == 0 ? random.Next(1, 40) : random.NextDouble() * 200.0;
                all.Add(ms);
                tracker.AddPingReply(0.0, ms / 1000.0);
                if (i % 997 != 0 && i != 3 * LatencyTracker.Window + 16) continue;
                double[] window = all.Skip(System.Math.Max(0, all.Count - LatencyTracker.Window)).OrderBy(v => v).ToArray();
                var summary = tracker.PingRoundTrip;
                Assert.AreEqual(window.Length, summary.Count);
                Assert.AreEqual(LatencyTracker.Percentile(window, window.Length, 0.50), summary.P50, 1e-9, "after " + (i + 1));
                Assert.AreEqual(LatencyTracker.Percentile(window, window.Length, 0.99), summary.P99, 1e-9, "after " + (i + 1));
                Assert.AreEqual(window[window.Length - 1], summary.Max, 1e-9);
            }
        }

        [Test]
        public void ASummaryOfAFullWindowAllocatesNothing()
        {
            var tracker = new LatencyTracker();
            for (int i = 0; i < 2 * LatencyTracker.Window; i++) tracker.AddControlReply(0.0, (i % 97) / 1000.0, 5.0, 3.0);
            LatencySummary warm = tracker.RoundTrip;
            long before = System.GC.GetAllocatedBytesForCurrentThread();
            double sum = 0;
            for (int i = 0; i < 1000; i++) sum += tracker.RoundTrip.P99 + tracker.ModelTime.P50;
            long allocated = System.GC.GetAllocatedBytesForCurrentThread() - before;
            Assert.AreEqual(0, allocated, "bytes allocated by 2000 summaries");
            Assert.AreEqual(1000 * (warm.P99 + 3.0), sum, 1e-6);
        }

        [Test]
        public void RetryDelaysDoubleUpToTheCapWithJitter()
        {
            var delay = new RetryDelay(0.25, 2.0, seed: 1);
            var waits = Enumerable.Range(0, 6).Select(i => delay.Next()).ToArray();
            double[] nominal = { 0.25, 0.5, 1.0, 2.0, 2.0, 2.0 };
            for (int i = 0; i < waits.Length; i++) Assert.That(waits[i], Is.InRange(nominal[i] / 2, nominal[i]), "try " + i);
            delay.Reset();
            Assert.That(delay.Next(), Is.InRange(0.125, 0.25));
        }
    }
}
