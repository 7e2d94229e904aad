using System;

namespace SMGDiff.Core.Control
{
    /// <summary>
    /// How devices become intensity. This is the client's half of control feel (what a press
    /// means); the server's ControlFeel is the other half (what an intensity does), and its skill
    /// table says which skill a press plays and how long a tapped one lasts.
    /// </summary>
    [Serializable]
    public class ControlMappingSettings
    {
        /// <summary>Keyboard intensity the moment a direction key goes down.</summary>
        public float KeyTapIntensity = 0.45f;

        /// <summary>Keyboard intensity once a direction has been held for KeyRampSeconds.</summary>
        public float KeyHeldIntensity = 0.75f;

        /// <summary>Seconds a direction must be held to go from tap to held intensity.</summary>
        public float KeyRampSeconds = 0.8f;

        /// <summary>Keyboard intensity with Shift held.</summary>
        public float SprintIntensity = 1f;

        /// <summary>Seconds for keyboard intensity to cover half the way to a new target (rise and Shift release).</summary>
        public float KeyIntensityHalflife = 0.1f;

        /// <summary>Stick magnitudes below this are noise: no movement.</summary>
        public float StickInnerDeadzone = 0.15f;

        /// <summary>Stick magnitudes above this count as fully pushed (worn sticks never reach 1).</summary>
        public float StickOuterDeadzone = 0.95f;

        /// <summary>Stick intensity is (magnitude past the deadzone) ^ exponent; above 1 keeps small pushes gentle.</summary>
        public float StickResponseExponent = 1.6f;
    }
}
