using System;
using SMGDiff.Core.Geometry;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Core.Playback
{
    /// <summary>One of a generation's trajectories (wished, predicted, blended) on the ground, in Unity's frame.</summary>
    public sealed class TrajectoryPath
    {
        /// <summary>The session frame of point 0.</summary>
        public int FirstFrame;

        /// <summary>Root positions on the ground (y = 0).</summary>
        public Vec3[] Points;

        /// <summary>Headings in Unity's frame, radians about +Y (0 facing +Z, positive towards +X).</summary>
        public float[] Headings;

        /// <summary>Rows (x, z, sin h, cos h) in the server's frame, as frames.trajectory sends them.</summary>
        public static TrajectoryPath FromServer(long firstFrame, FloatArray rows)
        {
            int count = rows.Shape[0];
            var path = new TrajectoryPath { FirstFrame = (int)firstFrame, Points = new Vec3[count], Headings = new float[count] };
            for (int row = 0; row < count; row++)
            {
                path.Points[row] = Handedness.MirrorPosition(new Vec3(rows[row, 0], 0f, rows[row, 1]));
                path.Headings[row] = Handedness.MirrorHeading((float)Math.Atan2(rows[row, 2], rows[row, 3]));
            }
            return path;
        }
    }
}
