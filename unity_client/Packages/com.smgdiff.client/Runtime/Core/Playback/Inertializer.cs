using System;
using SMGDiff.Core.Geometry;

namespace SMGDiff.Core.Playback
{
    /// <summary>
    /// Hides the jump where a new generation begins (a seam), in position and in velocity, as
    /// standard inertialization does (Bollo's inertialization, Holden's spring formulation): at a
    /// seam the old motion is carried on by one frame (a "ghost" frame, extrapolated from the two
    /// frames shown before); the difference ghost - new is kept as an offset on the root, the ball
    /// and every joint rotation, together with the difference of their velocities (old motion's
    /// minus new motion's, the new one read from the first two frames of the new generation), and
    /// the offset decays to zero as a critically damped spring released with that velocity. So
    /// neither the pose nor its velocity jumps, and the offset has halved after HalflifeSeconds
    /// when the velocities agree. A ball the model has let go of (ball control 0 at the seam)
    /// flies by physics, which is continuous by itself, and gets no offset: one would bend its
    /// flight. Frames pass through in arrival order, before buffering, so the result depends on
    /// frames alone, never on the render rate.
    /// </summary>
    public sealed class Inertializer
    {
        // (1 + u) e^(-u) = 1/2 at this u: an offset released at rest halves at t = halflife.
        const double HalvingRate = 1.6783469900166608;

        // Below this share of the starting offset the offset is dropped (well under a millimetre).
        const double NegligibleShare = 1e-4;

        readonly int fps;
        readonly PoseFrame lastShown;
        readonly PoseFrame beforeLastShown;
        readonly PoseFrame rawSeam;
        readonly Vec3[] rotationOffsets, rotationVelocities;
        int framesSeen;
        bool offsetActive, velocityKnown, ballOffsetOn;
        int seamIndex;
        Vec3 rootOffset, rootVelocity;
        Vec3 ballOffset, ballVelocity;

        public Inertializer(int fps, int jointCount, double halflifeSeconds)
        {
            this.fps = fps;
            lastShown = new PoseFrame(jointCount);
            beforeLastShown = new PoseFrame(jointCount);
            rawSeam = new PoseFrame(jointCount);
            rotationOffsets = new Vec3[jointCount];
            rotationVelocities = new Vec3[jointCount];
            HalflifeSeconds = halflifeSeconds;
        }

        /// <summary>Seconds until a seam's offset (released at rest) has halved; 0 or less switches inertialization off.</summary>
        public double HalflifeSeconds { get; set; }

        /// <summary>The share of a seam's position offset still applied `seconds` after it.</summary>
        public static double RemainingShare(double seconds, double halflifeSeconds)
        {
            if (halflifeSeconds <= 0) return 0;
            double u = HalvingRate * seconds / halflifeSeconds;
            return (1 + u) * Math.Exp(-u);
        }

        /// <summary>
        /// Seconds' worth of a seam's velocity offset in the offset `seconds` after it: t e^(-y t),
        /// which starts with slope 1 (the velocity is carried) and decays with the position term.
        /// </summary>
        public static double VelocityShare(double seconds, double halflifeSeconds)
        {
            if (halflifeSeconds <= 0) return 0;
            return seconds * Math.Exp(-HalvingRate * seconds / halflifeSeconds);
        }

        /// <summary>Turns a frame as the server sent it into the frame to show, in place.</summary>
        public void Process(PoseFrame frame)
        {
            if (framesSeen > 0 && frame.Index != lastShown.Index + 1) Reset();
            if (frame.IsSeam && framesSeen >= 2 && HalflifeSeconds > 0) StartOffset(frame);
            else if (offsetActive && !velocityKnown) TakeVelocity(frame);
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
            rawSeam.CopyFrom(frame);
            rootOffset = Extrapolate(beforeLastShown.Root, lastShown.Root) - frame.Root;
            // a new ball is shown where it lies, not blended from the old one
            ballOffsetOn = frame.BallControl > 0f && !frame.IsNewBall;
            ballOffset = ballOffsetOn ? Extrapolate(beforeLastShown.Ball, lastShown.Ball) - frame.Ball : Vec3.Zero;
            for (int joint = 0; joint < rotationOffsets.Length; joint++)
            {
                Quat last = lastShown.Rotations[joint];
                Quat ghost = (Step(beforeLastShown.Rotations[joint], last) * last).Normalized;
                rotationOffsets[joint] = (ghost * frame.Rotations[joint].Conjugate).ToScaledAxis();
            }
            // Until the next frame shows the new motion's velocity, the old one's is what is carried:
            // the seam frame itself depends on the position offset only.
            rootVelocity = ballVelocity = Vec3.Zero;
            for (int joint = 0; joint < rotationVelocities.Length; joint++) rotationVelocities[joint] = Vec3.Zero;
            seamIndex = frame.Index;
            offsetActive = true;
            velocityKnown = false;
        }

        /// <summary>The frame after a seam: velocity offset = old motion's step - new motion's step, per second.</summary>
        void TakeVelocity(PoseFrame frame)
        {
            float perSecond = fps;
            // lastShown is the ghost, beforeLastShown the old motion's last frame.
            rootVelocity = ((lastShown.Root - beforeLastShown.Root) - (frame.Root - rawSeam.Root)) * perSecond;
            if (ballOffsetOn)
                ballVelocity = ((lastShown.Ball - beforeLastShown.Ball) - (frame.Ball - rawSeam.Ball)) * perSecond;
            for (int joint = 0; joint < rotationVelocities.Length; joint++)
            {
                Vec3 oldTurn = Step(beforeLastShown.Rotations[joint], lastShown.Rotations[joint]).ToScaledAxis();
                Vec3 newTurn = Step(rawSeam.Rotations[joint], frame.Rotations[joint]).ToScaledAxis();
                rotationVelocities[joint] = (oldTurn - newTurn) * perSecond;
            }
            velocityKnown = true;
        }

        void ApplyOffset(PoseFrame frame)
        {
            double seconds = (frame.Index - seamIndex) / (double)fps;
            float share = (float)RemainingShare(seconds, HalflifeSeconds);
            float carried = (float)VelocityShare(seconds, HalflifeSeconds);
            frame.Root += rootOffset * share + rootVelocity * carried;
            frame.Ball += ballOffset * share + ballVelocity * carried;
            for (int joint = 0; joint < rotationOffsets.Length; joint++)
            {
                Vec3 offset = rotationOffsets[joint] * share + rotationVelocities[joint] * carried;
                frame.Rotations[joint] = (Quat.FromScaledAxis(offset) * frame.Rotations[joint]).Normalized;
            }
            // Past the spring's turn both terms only shrink; below a negligible share they are dropped.
            if (share < NegligibleShare && seconds * HalvingRate > HalflifeSeconds) offsetActive = false;
        }

        /// <summary>The rotation that takes `from` to `to` (left-multiplied, as the offsets are).</summary>
        static Quat Step(Quat from, Quat to) => to * from.Conjugate;

        static Vec3 Extrapolate(Vec3 beforeLast, Vec3 last) => last + (last - beforeLast);
    }
}
