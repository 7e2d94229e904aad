namespace SMGDiff.Core.Protocol
{
    /// <summary>Opens a session. Seed, feel, token and resume are optional (null: left out).</summary>
    public sealed class Hello : Message
    {
        public const string TypeName = "hello";
        public override string Type => TypeName;

        public string Version = ProtocolVersion.Current;
        public string Client;
        public string Token;
        public long? Seed;
        public MsgValue Feel;
        public string Resume;

        public override MsgValue ToValue()
        {
            return Fields().Add("version", Version).Add("client", Client).AddIfPresent("token", Token)
                .AddIfPresent("seed", Seed).AddIfPresent("feel", Feel).AddIfPresent("resume", Resume).Build();
        }

        public static Hello FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, TypeName);
            return new Hello
            {
                Version = fields.String("version"),
                Client = fields.String("client"),
                Token = fields.OptionalString("token"),
                Seed = fields.OptionalLong("seed"),
                Feel = fields.OptionalMap("feel"),
                Resume = fields.OptionalString("resume"),
            };
        }
    }

    /// <summary>The current input, asking for `Frames` new frames (null: the server's default, 1).</summary>
    public sealed class ControlMessage : Message
    {
        public const string TypeName = "control";
        public override string Type => TypeName;

        public long Seq;
        /// <summary>The client's clock when it read the input, seconds; echoed for latency.</summary>
        public double Time;
        /// <summary>Wished direction on the ground in the server frame (x, z); its length is ignored.</summary>
        public double DirectionX, DirectionZ;
        public double Intensity;
        public string Skill;
        public int? Frames;
        /// <summary>True: a new ball at rest at the player's feet before these frames (since 1.2); null: left out.</summary>
        public bool? NewBall;

        /// <summary>A copy with the connection's sequence number and clock, so the caller may reuse its own.</summary>
        public ControlMessage Stamped(long seq, double time)
        {
            var copy = (ControlMessage)MemberwiseClone();
            copy.Seq = seq;
            copy.Time = time;
            return copy;
        }

        public override MsgValue ToValue()
        {
            return Fields().Add("seq", Seq).Add("time", Time)
                .Add("direction", MsgValue.Array(MsgValue.From(DirectionX), MsgValue.From(DirectionZ)))
                .Add("intensity", Intensity).Add("skill", Skill).AddIfPresent("frames", Frames)
                .AddIfPresent("new_ball", NewBall).Build();
        }

        public static ControlMessage FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, TypeName);
            var direction = fields.Get("direction");
            if (direction.Kind != MsgKind.Array || direction.Items.Count != 2)
            {
                throw new ProtocolException("control.direction: expected an array of 2 numbers, got " + direction);
            }
            var frames = fields.OptionalLong("frames");
            return new ControlMessage
            {
                Seq = fields.Long("seq"),
                Time = fields.Double("time"),
                DirectionX = direction.Items[0].AsDouble(),
                DirectionZ = direction.Items[1].AsDouble(),
                Intensity = fields.Double("intensity"),
                Skill = fields.String("skill"),
                Frames = frames.HasValue ? checked((int)frames.Value) : (int?)null,
                NewBall = fields.OptionalBool("new_ball"),
            };
        }
    }

    /// <summary>Changes the session's ControlFeel: field name to new value.</summary>
    public sealed class Config : Message
    {
        public const string TypeName = "config";
        public override string Type => TypeName;

        public long Seq;
        public MsgValue Feel;

        public override MsgValue ToValue() { return Fields().Add("seq", Seq).Add("feel", Feel).Build(); }

        public static Config FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, TypeName);
            return new Config { Seq = fields.Long("seq"), Feel = fields.Map("feel") };
        }
    }

    /// <summary>Puts the player back at frame 0, with a new seed or (null) the session's.</summary>
    public sealed class Reset : Message
    {
        public const string TypeName = "reset";
        public override string Type => TypeName;

        public long Seq;
        public long? Seed;

        public override MsgValue ToValue() { return Fields().Add("seq", Seq).AddIfPresent("seed", Seed).Build(); }

        public static Reset FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, TypeName);
            return new Reset { Seq = fields.Long("seq"), Seed = fields.OptionalLong("seed") };
        }
    }

    /// <summary>Measures the round trip and keeps the session alive.</summary>
    public sealed class Ping : Message
    {
        public const string TypeName = "ping";
        public override string Type => TypeName;

        public long Seq;
        public double Time;

        public override MsgValue ToValue() { return Fields().Add("seq", Seq).Add("time", Time).Build(); }

        public static Ping FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, TypeName);
            return new Ping { Seq = fields.Long("seq"), Time = fields.Double("time") };
        }
    }

    /// <summary>Ends the session; the same message goes both ways.</summary>
    public sealed class Bye : Message
    {
        public const string TypeName = "bye";
        public override string Type => TypeName;

        public override MsgValue ToValue() { return Fields().Build(); }
    }
}
