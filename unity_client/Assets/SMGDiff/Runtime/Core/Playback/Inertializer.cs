using System;
using SMGDiff.Core.Geometry;

namespace SMGDiff.Core.Playback
{
    /// <summary>
    /// Hides the jump where a new generation begins (a seam). At a seam the old motion is carried
    /// on by one frame (a "ghost" frame, extrapolated from the two frames shown before), the
    /// difference ghost - new is kept as an offset on the root, the ball and every joint rotation,
    /// and the offset decays to zero as a critically damped spring released at rest: it starts
    /// with zero velocity (so the pose moves with the new motion at once) and has halved after
    /// HalflifeSeconds. Frames pass through in arrival order, before buffering, so the result
    /// depends on frames alone, never on the render rate.
    /// </summary>
    public sealed class Inertializer
    {
        // (1 + u) e^(-u) = 1/2 at this u: the spring's offset halves at t = halflife.
        const double HalvingRate = 1.6783469900166608;

        // Below this share of the starting offset the offset is dropped (well under a millimetre).
        const double NegligibleShare = 1e-4;

        readonly int fps;
        readonly PoseFrame lastShown;
        readonly PoseFrame beforeLastShown;
        readonly Vec3[] rotationOffsets;
        int framesSeen;
        bool offsetActive;
        int seamIndex;
        Vec3 rootOffset;
        Vec3 ballOffset;

        public Inertializer(int fps, int jointCount, double halflifeSeconds)
        {
            this.fps = fps;
            lastShown = new PoseFrame(jointCount);
            beforeLastShown = new PoseFrame(jointCount);
            rotationOffsets = new Vec3[jointCount];
            HalflifeSeconds = halflifeSeconds;
        }

        /// <summary>Seconds until a seam's offset has halved; 0 or less switches inertialization off.</summary>
        public double HalflifeSeconds { get; set; }

        /// <summary>The share of a seam's offset still applied `seconds` after it.</summary>
        public static double RemainingShare(double seconds, double halflifeSeconds)
        {
            if (halflifeSeconds <= 0) return 0;
            double u = HalvingRate * seconds / halflifeSeconds;
            return (1 + u) * Math.Exp(-u);
        }

        /// <summary>Turns a frame as the server sent it into the frame to show, in place.</summary>
        public void Process(PoseFrame frame)
        {
            if (framesSeen > 0 && frame.Index != lastShown.Index + 1) Reset();
            if (frame.IsSeam && framesSeen >= 2 && HalflifeSeconds > 0) StartOffset(frame);
            if (offsetActive) ApplyOffset(frame);
            beforeLastShown.CopyFrom(lastShown);
            lastShown.CopyFrom(frame);
            framesSeen++;
        }

        /// <summary>Forgets history and offset: the next frame is shown as it comes (a new session, a gap).</summary>
        public void Reset()
        {
            framesSeen = 0;
            offsetActive = false;
        }

        void StartOffset(PoseFrame frame)
        {
            rootOffset = Extrapolate(beforeLastShown.Root, lastShown.Root) - frame.Root;
            ballOffset = Extrapolate(beforeLastShown.Ball, lastShown.Ball) - frame.Ball;
            for (int joint = 0; joint < rotationOffsets.Length; joint++)
            {
                Quat last = lastShown.Rotations[joint];
                Quat step = last * beforeLastShown.Rotations[joint].Conjugate;
                Quat ghost = (step * last).Normalized;
                rotationOffsets[joint] = (ghost * frame.Rotations[joint].Conjugate).ToScaledAxis();
            }
            seamIndex = frame.Index;
            offsetActive = true;
        }

        void ApplyOffset(PoseFrame frame)
        {
            float share = (float)RemainingShare((frame.Index - seamIndex) / (double)fps, HalflifeSeconds);
            frame.Root += rootOffset * share;
            frame.Ball += ballOffset * share;
            for (int joint = 0; joint < rotationOffsets.Length; joint++)
                frame.Rotations[joint] = (Quat.FromScaledAxis(rotationOffsets[joint] * share) * frame.Rotations[joint]).Normalized;
            if (share < NegligibleShare) offsetActive = false;
        }

        static Vec3 Extrapolate(Vec3 beforeLast, Vec3 last) => last + (last - beforeLast);
    }
}
