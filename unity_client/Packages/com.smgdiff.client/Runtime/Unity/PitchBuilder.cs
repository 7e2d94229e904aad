using UnityEngine;

namespace SMGDiff.Unity
{
    /// <summary>
    /// A football pitch made of primitives: 68 m wide (x) and 105 m long (z), the long axis along
    /// +Z where the footballer faces at the start, with mown stripes (they show speed and
    /// direction at a glance), touchlines, the halfway line, the centre circle and penalty boxes.
    /// </summary>
    public static class PitchBuilder
    {
        const float Width = 68f, Length = 105f, LineWidth = 0.12f, LineHeight = 0.004f;
        const int Stripes = 14;
        static readonly Color Grass = new Color(0.22f, 0.55f, 0.22f);
        static readonly Color GrassMown = new Color(0.26f, 0.62f, 0.26f);
        static readonly Color Chalk = new Color(0.95f, 0.95f, 0.95f);

        public static GameObject Build(Transform parent)
        {
            var pitch = new GameObject("Pitch").transform;
            pitch.SetParent(parent, false);
            float stripe = Length / Stripes;
            for (int i = 0; i < Stripes; i++)
            {
                // Cubes, not planes: a plane is one-sided and 10 m wide, a cube is exact and closed.
                GameObject grass = MaterialPalette.Primitive(PrimitiveType.Cube, "grass " + i, pitch, i % 2 == 0 ? Grass : GrassMown);
                grass.transform.localPosition = new Vector3(0f, -0.05f, -Length / 2f + stripe * (i + 0.5f));
                grass.transform.localScale = new Vector3(Width + 8f, 0.1f, stripe);
            }
            Line(pitch, 0f, -Length / 2f, Width, true);
            Line(pitch, 0f, Length / 2f, Width, true);
            Line(pitch, -Width / 2f, 0f, Length, false);
            Line(pitch, Width / 2f, 0f, Length, false);
            Line(pitch, 0f, 0f, Width, true);
            Circle(pitch, 9.15f);
            foreach (float end in new[] { -1f, 1f }) PenaltyBox(pitch, end);
            return pitch.gameObject;
        }

        static void Line(Transform pitch, float x, float z, float length, bool acrossX)
        {
            GameObject line = MaterialPalette.Primitive(PrimitiveType.Cube, "line", pitch, Chalk);
            line.transform.localPosition = new Vector3(x, LineHeight / 2f, z);
            line.transform.localScale = acrossX ? new Vector3(length, LineHeight, LineWidth) : new Vector3(LineWidth, LineHeight, length);
        }

        static void Circle(Transform pitch, float radius)
        {
            const int segments = 48;
            float segment = 2f * Mathf.PI * radius / segments;
            for (int i = 0; i < segments; i++)
            {
                float angle = (i + 0.5f) * 2f * Mathf.PI / segments;
                GameObject piece = MaterialPalette.Primitive(PrimitiveType.Cube, "centre circle", pitch, Chalk);
                piece.transform.localPosition = new Vector3(Mathf.Sin(angle) * radius, LineHeight / 2f, Mathf.Cos(angle) * radius);
                piece.transform.localRotation = Quaternion.Euler(0f, angle * Mathf.Rad2Deg, 0f);
                piece.transform.localScale = new Vector3(segment * 1.05f, LineHeight, LineWidth);
            }
        }

        // 40.3 m x 16.5 m boxes at each goal line (end = -1 or +1).
        static void PenaltyBox(Transform pitch, float end)
        {
            const float boxWidth = 40.3f, boxDepth = 16.5f;
            float goalLine = end * Length / 2f;
            float inner = goalLine - end * boxDepth;
            Line(pitch, 0f, inner, boxWidth, true);
            Line(pitch, -boxWidth / 2f, (goalLine + inner) / 2f, boxDepth, false);
            Line(pitch, boxWidth / 2f, (goalLine + inner) / 2f, boxDepth, false);
        }
    }
}
