using System.Runtime.CompilerServices;

// The PlayMode smoke tests (Tests/Runtime) end a session as a script reload would (SessionClient.EndForScriptReload).
[assembly: InternalsVisibleTo("SMGDiff.Tests.PlayMode")]
