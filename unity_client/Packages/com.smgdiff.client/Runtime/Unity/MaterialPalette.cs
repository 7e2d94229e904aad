using System.Collections.Generic;
using UnityEngine;

namespace SMGDiff.Unity
{
    /// <summary>
    /// Plain coloured materials for the code-built scene, one per colour, made from the default
    /// material of a primitive so they work with whatever render pipeline the project uses.
    /// </summary>
    public static class MaterialPalette
    {
        static readonly Dictionary<Color, Material> byColor = new Dictionary<Color, Material>();

        public static Material For(Renderer template, Color color)
        {
            if (byColor.TryGetValue(color, out Material material) && material != null) return material;
            material = new Material(template.sharedMaterial) { color = color };
            byColor[color] = material;
            return material;
        }

        /// <summary>A primitive with the given colour and no collider (nothing in the demo collides).</summary>
        public static GameObject Primitive(PrimitiveType type, string name, Transform parent, Color color)
        {
            GameObject shape = GameObject.CreatePrimitive(type);
            shape.name = name;
            shape.transform.SetParent(parent, false);
            Object.Destroy(shape.GetComponent<Collider>());
            var renderer = shape.GetComponent<MeshRenderer>();
            renderer.sharedMaterial = For(renderer, color);
            return shape;
        }
    }
}
