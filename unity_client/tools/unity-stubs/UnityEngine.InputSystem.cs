// COMPILE-ONLY STUB of the part of the Input System package (com.unity.inputsystem 1.19,
// assembly Unity.InputSystem) that ControlInputReader uses. Nothing here runs: every member
// throws. Signatures follow the package's scripting reference.
using System;

namespace UnityEngine.InputSystem
{
    public class InputActionAsset : ScriptableObject
    {
        public InputActionMap FindActionMap(string nameOrId, bool throwIfNotFound = false) => throw null;
        public InputAction FindAction(string actionNameOrId, bool throwIfNotFound = false) => throw null;
        public void Enable() => throw null;
        public void Disable() => throw null;
    }

    public sealed class InputActionMap
    {
        public InputAction FindAction(string actionNameOrId, bool throwIfNotFound = false) => throw null;
        public void Enable() => throw null;
        public void Disable() => throw null;
    }

    public sealed class InputAction
    {
        public TValue ReadValue<TValue>() where TValue : struct => throw null;
        public bool IsPressed() => throw null;
        public bool WasPressedThisFrame() => throw null;
    }
}
