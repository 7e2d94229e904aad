using System;
using System.Linq;
using SMGDiff.Core.Control;
using SMGDiff.Unity;
using UnityEditor;
using UnityEngine;

namespace SMGDiff.Editor
{
    /// <summary>
    /// The ControlFeel inspector: a slider per field with the server's help as tooltip and the
    /// server's range, a range slider per skill speed, and buttons to save the values as a new
    /// preset, switch the running demo to this preset, take the server's current values, or go
    /// back to the server's defaults. Ranges and help come from the server's feel schema (the
    /// running session's, else the built-in copy of it), the field list from Core's ControlFeel,
    /// so a new field shows up here without editing this file.
    /// </summary>
    [CustomEditor(typeof(ControlFeelAsset))]
    public sealed class ControlFeelAssetEditor : UnityEditor.Editor
    {
        public override void OnInspectorGUI()
        {
            var asset = (ControlFeelAsset)target;
            SessionClient running = Application.isPlaying ? SessionClient.Active : null;
            FeelSchema schema = running != null && running.Session != null ? running.Session.Feel.Schema : FeelSchema.Builtin;
            EditorGUILayout.HelpBox(Status(asset, running), MessageType.Info);

            serializedObject.Update();
            SerializedProperty feel = serializedObject.FindProperty(nameof(ControlFeelAsset.Feel));
            EditorGUILayout.LabelField("Speed per skill, m/s (lightest press .. full press)", EditorStyles.boldLabel);
            SerializedProperty speeds = feel.FindPropertyRelative(nameof(ControlFeel.Speeds));
            FeelFieldSpec speedSpec = schema.Find(ControlFeel.SpeedsWireName);
            for (int i = 0; i < speeds.arraySize; i++) DrawSpeeds(speeds.GetArrayElementAtIndex(i), speedSpec);
            EditorGUILayout.Space();
            EditorGUILayout.LabelField("Response", EditorStyles.boldLabel);
            foreach (var pair in ControlFeel.Fields) DrawField(feel.FindPropertyRelative(pair.Key.Name), pair.Value, schema.Find(pair.Value.WireName));
            serializedObject.ApplyModifiedProperties();

            EditorGUILayout.Space();
            DrawButtons(asset, running, schema);
        }

        static string Status(ControlFeelAsset asset, SessionClient running)
        {
            if (running == null || running.Session == null)
                return "Enter Play mode with the demo scene to tune live: every change is sent to the server as you make it, and stays in this preset afterwards.";
            if (running.Feel != asset) return "Playing with another preset (" + (running.Feel != null ? running.Feel.name : "none") + "). 'Use this preset now' switches to this one.";
            var sync = running.Session.Feel;
            if (sync.Refusal != null) return "Live. The server refused the last change: " + sync.Refusal;
            return "Live: changes go to the server as you make them (" + sync.Accepted + " accepted so far).";
        }

        static void DrawSpeeds(SerializedProperty entry, FeelFieldSpec spec)
        {
            SerializedProperty skill = entry.FindPropertyRelative(nameof(SkillSpeeds.Skill));
            SerializedProperty slowest = entry.FindPropertyRelative(nameof(SkillSpeeds.Slowest));
            SerializedProperty fastest = entry.FindPropertyRelative(nameof(SkillSpeeds.Fastest));
            float low = (float)slowest.doubleValue, high = (float)fastest.doubleValue;
            var label = new GUIContent(skill.stringValue + string.Format("  {0:0.0}-{1:0.0}", low, high), spec != null ? spec.Help : "");
            // Only a real edit writes back: a float round trip would change the stored double on every repaint.
            EditorGUI.BeginChangeCheck();
            EditorGUILayout.MinMaxSlider(label, ref low, ref high, spec != null ? (float)spec.Min : 0f, spec != null ? (float)spec.Max : high);
            if (!EditorGUI.EndChangeCheck()) return;
            slowest.doubleValue = Math.Round(low, 2);
            fastest.doubleValue = Math.Round(high, 2);
        }

        static void DrawField(SerializedProperty property, FeelFieldAttribute field, FeelFieldSpec spec)
        {
            string name = ObjectNames.NicifyVariableName(property.name);
            if (spec == null || spec.Kind == FeelFieldKind.Unknown)
            {
                // A field this server does not list (or cannot say how to edit) is not sent.
                EditorGUILayout.LabelField(new GUIContent(name, "(" + field.WireName + ")"), new GUIContent("not offered by this server"));
                return;
            }
            string unit = spec.Unit.Length > 0 ? ", " + spec.Unit : "";
            var label = new GUIContent(name, spec.Help + "\n(" + field.WireName + unit + ": " + spec.RangeText() + ")");
            EditorGUI.BeginChangeCheck();
            if (property.propertyType == SerializedPropertyType.String)
            {
                int chosen = EditorGUILayout.Popup(label, Math.Max(0, Array.IndexOf(spec.Options, property.stringValue)),
                                                   spec.Options.Select(option => new GUIContent(option)).ToArray());
                if (EditorGUI.EndChangeCheck()) property.stringValue = spec.Options[chosen];
            }
            else if (property.propertyType == SerializedPropertyType.Integer)
            {
                int value = EditorGUILayout.IntSlider(label, property.intValue, (int)spec.Min, (int)spec.Max);
                if (EditorGUI.EndChangeCheck()) property.intValue = value;
            }
            else
            {
                float value = EditorGUILayout.Slider(label, (float)property.doubleValue, (float)spec.Min, (float)spec.Max);
                if (EditorGUI.EndChangeCheck()) property.doubleValue = Math.Round(value, 3);
            }
        }

        static void DrawButtons(ControlFeelAsset asset, SessionClient running, FeelSchema schema)
        {
            using (new EditorGUILayout.HorizontalScope())
            {
                if (GUILayout.Button(new GUIContent("Save as new preset...", "Writes these values to a new preset asset."))) SaveCopy(asset);
                if (GUILayout.Button(new GUIContent("Server defaults", "The defaults the server's feel schema gives.")))
                {
                    var defaults = new ControlFeel();
                    defaults.ReadFrom(schema.Defaults());
                    Replace(asset, defaults, "Reset control feel to the server's defaults");
                }
            }
            if (running == null) return;
            using (new EditorGUILayout.HorizontalScope())
            {
                if (running.Feel != asset && GUILayout.Button("Use this preset now")) running.UseFeel(asset);
                if (running.Session != null && running.Session.Welcome != null && GUILayout.Button(new GUIContent("Take the server's values", "Copies the feel the server runs now into this preset.")))
                    Replace(asset, running.Session.Feel.Confirmed.Clone(), "Take the server's control feel");
            }
        }

        static void Replace(ControlFeelAsset asset, ControlFeel feel, string undoName)
        {
            Undo.RecordObject(asset, undoName);
            asset.Feel = feel;
            EditorUtility.SetDirty(asset);
            asset.NotifyEdited();
        }

        static void SaveCopy(ControlFeelAsset asset)
        {
            string path = EditorUtility.SaveFilePanelInProject("Save control feel preset", asset.name + " Copy", "asset",
                                                               "Choose where to save the new preset (a folder of your Assets/: presets inside an installed package are read-only).");
            if (string.IsNullOrEmpty(path)) return;
            ControlFeelAsset copy = CreateInstance<ControlFeelAsset>();
            copy.Feel = asset.Feel.Clone();
            AssetDatabase.CreateAsset(copy, path);
            AssetDatabase.SaveAssets();
            EditorGUIUtility.PingObject(copy);
            Selection.activeObject = copy;
        }
    }
}
