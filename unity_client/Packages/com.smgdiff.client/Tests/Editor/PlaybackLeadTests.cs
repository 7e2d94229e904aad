using NUnit.Framework;
using SMGDiff.Core.Net;
using SMGDiff.Core.Playback;

namespace SMGDiff.Tests
{
    [TestFixture]
    public class PlaybackLeadTests
    {
        static LatencySummary RoundTrip(double p99Ms, int count = 100) => new LatencySummary { Count = count, P50 = p99Ms / 2, P99 = p99Ms, Max = p99Ms };

        [TestCase(83.0, ExpectedResult = 3)]     // the p99 measured here: the old fixed lead of 2 fell short
        [TestCase(66.0, ExpectedResult = 2)]
        [TestCase(200.0, ExpectedResult = 6)]
        [TestCase(5.0, ExpectedResult = 2)]      // never below the configured lead
        [TestCase(2000.0, ExpectedResult = 8)]   // nor above the most
        public int TheLeadCoversTheP99RoundTrip(double p99Ms) => PlaybackLead.For(RoundTrip(p99Ms), 30, 2, 8);

        [Test]
        public void TooFewRoundTripsKeepTheConfiguredLead()
        {
            Assert.AreEqual(2, PlaybackLead.For(RoundTrip(500.0, PlaybackLead.MinimumSamples - 1), 30, 2, 8));
            Assert.AreEqual(8, PlaybackLead.For(RoundTrip(500.0, PlaybackLead.MinimumSamples), 30, 2, 8));
        }

        [Test]
        public void AFasterServerNeedsFewerFramesAtAHigherRate()
        {
            Assert.AreEqual(5, PlaybackLead.For(RoundTrip(83.0), 60, 1, 10), "83 ms is 5 frames at 60 fps");
        }

        [Test]
        public void ABadRangeIsRefused()
        {
            Assert.Throws<System.ArgumentOutOfRangeException>(() => PlaybackLead.For(RoundTrip(10), 30, 0, 8));
            Assert.Throws<System.ArgumentOutOfRangeException>(() => PlaybackLead.For(RoundTrip(10), 30, 5, 4));
        }
    }
}
