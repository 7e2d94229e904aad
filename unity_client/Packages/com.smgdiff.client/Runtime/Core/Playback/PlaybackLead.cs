using System;
using SMGDiff.Core.Net;

namespace SMGDiff.Core.Playback
{
    /// <summary>
    /// How many frames to keep queued so that a reply normally arrives before its frame is due:
    /// a control asked for when a frame enters the queue is answered one round trip later, and
    /// the queue covers LeadFrames / fps seconds, so the lead covers the p99 round trip. Below
    /// MinimumSamples round trips the configured lead stands (too few to trust a p99).
    /// </summary>
    public static class PlaybackLead
    {
        public const int MinimumSamples = 30;

        /// <summary>The lead for the measured round trips, between `least` and `most` frames.</summary>
        public static int For(LatencySummary roundTrip, int fps, int least, int most)
        {
            if (least < 1 || most < least) throw new ArgumentOutOfRangeException(nameof(least), "need 1 <= least <= most");
            if (roundTrip.Count < MinimumSamples) return least;
            double frameMs = 1000.0 / fps;
            int covering = (int)Math.Ceiling(roundTrip.P99 / frameMs - 1e-9);
            return Math.Max(least, Math.Min(most, covering));
        }
    }
}
