using System;
using System.Collections.Generic;

namespace SMGDiff.Core.Playback
{
    /// <summary>
    /// Plays server frames on time at the server's fps while the game renders at any rate. The
    /// playhead is a fractional session frame number that moves fps frames per second; a render
    /// frame shows the pose between the two frames around it. When the next frame has not come
    /// yet the playhead waits on the newest one (the body holds still) rather than guessing ahead,
    /// and the buffer asks for frames so that LeadFrames frames stay queued beyond the playhead.
    /// </summary>
    public sealed class PlaybackBuffer
    {
        readonly List<PoseFrame> frames = new List<PoseFrame>();
        int outstandingRequests;

        public PlaybackBuffer(int fps, int leadFrames)
        {
            if (fps <= 0) throw new ArgumentOutOfRangeException(nameof(fps), fps, "frames per second must be positive");
            Fps = fps;
            LeadFrames = leadFrames;
        }

        public int Fps { get; }

        /// <summary>
        /// Frames kept queued beyond the one on screen. Each is 1/fps of added latency and of
        /// cover against a late reply; at least 1 is needed to interpolate.
        /// </summary>
        public int LeadFrames { get; set; }

        /// <summary>The playhead, in session frames (frame k is shown whole at Position == k).</summary>
        public double Position { get; private set; }

        public bool HasFrames => frames.Count > 0;

        /// <summary>The newest frame received, or -1 before any.</summary>
        public int NewestIndex => frames.Count > 0 ? frames[frames.Count - 1].Index : -1;

        /// <summary>Frames held: the one on screen and those queued beyond it.</summary>
        public int QueuedFrames => frames.Count;

        /// <summary>Render frames on which the playhead had to wait for a frame (late replies).</summary>
        public int StarvedRenderFrames { get; private set; }

        /// <summary>Takes the next frame. A frame already held is ignored; one that does not follow the newest
        /// (a reset session starts at 0 again, a resumed one may skip ahead) restarts playback there.</summary>
        public void Add(PoseFrame frame)
        {
            if (outstandingRequests > 0) outstandingRequests--;
            if (frames.Count > 0 && frame.Index == NewestIndex + 1)
            {
                frames.Add(frame);
                return;
            }
            if (frames.Count > 0 && frame.Index >= frames[0].Index && frame.Index <= NewestIndex) return;
            frames.Clear();
            frames.Add(frame);
            Position = frame.Index;
        }

        /// <summary>Moves the playhead by one render frame's duration.</summary>
        public void Advance(double seconds)
        {
            if (frames.Count == 0 || seconds <= 0) return;
            double target = Position + seconds * Fps;
            if (target > NewestIndex)
            {
                target = NewestIndex;
                StarvedRenderFrames++;
            }
            Position = target;
            int shown = (int)Math.Floor(Position);
            int behind = shown - frames[0].Index;
            if (behind > 0) frames.RemoveRange(0, behind);
        }

        /// <summary>How many frames the next control should ask for to keep LeadFrames queued.</summary>
        public int FramesWanted(int maxPerControl)
        {
            int queuedAhead = frames.Count == 0 ? -1 : NewestIndex - (int)Math.Floor(Position);
            int wanted = LeadFrames - queuedAhead - outstandingRequests;
            return Math.Max(0, Math.Min(maxPerControl, wanted));
        }

        /// <summary>Counts frames a sent control asked for, until they arrive.</summary>
        public void NoteRequested(int count) => outstandingRequests += count;

        /// <summary>For a lost connection: requests sent on it will never be answered.</summary>
        public void ForgetRequests() => outstandingRequests = 0;

        /// <summary>Writes the pose at the playhead into `pose`; false before the first frame.</summary>
        public bool Sample(PoseFrame pose)
        {
            if (frames.Count == 0) return false;
            int shown = (int)Math.Floor(Position);
            int at = shown - frames[0].Index;
            float between = (float)(Position - shown);
            if (between <= 0f || at + 1 >= frames.Count) pose.CopyFrom(frames[at]);
            else pose.SetBetween(frames[at], frames[at + 1], between);
            return true;
        }

        /// <summary>Drops every frame and request (a new session, a reset).</summary>
        public void Clear()
        {
            frames.Clear();
            outstandingRequests = 0;
            Position = 0;
        }
    }
}
