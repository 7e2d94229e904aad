using System;
using SMGDiff.Core.Control;
using UnityEngine;

namespace SMGDiff.Unity
{
    /// <summary>
    /// A ControlFeel preset. While playing, every inspector change is sent to the server as a
    /// `config` message (the session diffs it against what the server last confirmed), so a
    /// designer tunes the feel with the footballer running; the values stay in the asset after
    /// Play mode ends, which makes the asset the preset.
    /// </summary>
    [CreateAssetMenu(fileName = "ControlFeel", menuName = "SMGDiff/Control Feel Preset", order = 0)]
    public sealed class ControlFeelAsset : ScriptableObject
    {
        public ControlFeel Feel = new ControlFeel();

        /// <summary>Raised when the asset's values changed (an inspector edit, a preset loaded).</summary>
        public event Action<ControlFeelAsset> Edited;

        /// <summary>For code that sets Feel directly (the editor's buttons): Unity calls OnValidate only for inspector edits.</summary>
        public void NotifyEdited() => Edited?.Invoke(this);

        void OnValidate() => NotifyEdited();
    }
}
