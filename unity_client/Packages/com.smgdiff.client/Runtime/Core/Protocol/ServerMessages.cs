namespace SMGDiff.Core.Protocol
{
    /// <summary>Answers hello: the session and every model fact a client needs (skeleton, fps, skills).</summary>
    public sealed class Welcome : Message
    {
        public const string TypeName = "welcome";
        public override string Type => TypeName;

        public string Version;
        public string Server;
        public string TrajectoryModel, MotionModel;
        public string Session;
        public bool Resumed;
        public long Seed;
        public int Fps;
        public string[] JointNames;
        public int[] Parents;
        /// <summary>[joints, 3]: each joint's offset from its parent in the parent's frame, metres.</summary>
        public FloatArray RestOffsets;
        public string[] Skills;
        public double BallRadius;
        /// <summary>The session's current ControlFeel, every field.</summary>
        public MsgValue Feel;
        public ServerLimits Limits;
        /// <summary>
        /// Since 1.1: every ControlFeel field's type, unit, range, default and help, as an array of
        /// maps (PROTOCOL.md, "The feel's schema"); null from a 1.0 server. Control.FeelSchema reads it.
        /// </summary>
        public MsgValue FeelSchema;
        /// <summary>
        /// Since 1.2: each skill's index, display name, ball and input, as an array of maps
        /// (PROTOCOL.md, "The skill table"); null from an older server. Control.SkillTable reads it.
        /// </summary>
        public MsgValue SkillTable;
        /// <summary>
        /// Since 1.1: why hello.resume did not resume (`ended`, `in_use`, `server_restarted`:
        /// PROTOCOL.md section 5), so this is a new session and a new player; null when it resumed
        /// or when no resume was asked for.
        /// </summary>
        public string ResumeFailed;

        public int JointCount => JointNames.Length;

        public override MsgValue ToValue()
        {
            var model = MsgValue.Map().Add("trajectory", TrajectoryModel).Add("motion", MotionModel).Build();
            return Fields().Add("version", Version).Add("server", Server).Add("model", model)
                .Add("session", Session).Add("resumed", Resumed).Add("seed", Seed).Add("fps", Fps)
                .Add("joint_names", MsgValue.Strings(JointNames)).Add("parents", MsgValue.Integers(Parents))
                .Add("rest_offsets", RestOffsets.ToValue()).Add("skills", MsgValue.Strings(Skills))
                .Add("ball_radius", BallRadius).Add("feel", Feel).Add("limits", Limits.ToValue())
                .AddIfPresent("feel_schema", FeelSchema).AddIfPresent("skill_table", SkillTable)
                .AddIfPresent("resume_failed", ResumeFailed).Build();
        }

        public static Welcome FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, TypeName);
            var model = new MessageFields(fields.Map("model"), "welcome.model");
            var welcome = new Welcome
            {
                Version = fields.String("version"),
                Server = fields.String("server"),
                TrajectoryModel = model.String("trajectory"),
                MotionModel = model.String("motion"),
                Session = fields.String("session"),
                Resumed = fields.Bool("resumed"),
                Seed = fields.Long("seed"),
                Fps = fields.Int("fps"),
                JointNames = fields.Strings("joint_names"),
                Parents = fields.Ints("parents"),
                RestOffsets = fields.Floats("rest_offsets"),
                Skills = fields.Strings("skills"),
                BallRadius = fields.Double("ball_radius"),
                Feel = fields.Map("feel"),
                Limits = ServerLimits.FromValue(fields.Map("limits")),
                FeelSchema = fields.Optional("feel_schema"),
                SkillTable = fields.Optional("skill_table"),
                ResumeFailed = fields.OptionalString("resume_failed"),
            };
            int joints = welcome.JointNames.Length;
            if (welcome.Parents.Length != joints || !welcome.RestOffsets.HasShape(joints, 3))
            {
                throw new ProtocolException("welcome: " + joints + " joint names, " + welcome.Parents.Length +
                                            " parents and rest_offsets of shape " + welcome.RestOffsets.ShapeText() + " disagree");
            }
            for (int joint = 0; joint < joints; joint++)
            {
                int parent = welcome.Parents[joint];
                if (parent >= joint || (parent < 0 && (parent != -1 || joint != 0)))
                {
                    throw new ProtocolException("welcome.parents: joint " + joint + " has parent " + parent +
                                                " (joint 0 is the root with -1, every other parent comes before its child)");
                }
            }
            if (welcome.Fps <= 0) throw new ProtocolException("welcome.fps: " + welcome.Fps + " is not a frame rate");
            return welcome;
        }
    }

    /// <summary>welcome.limits.</summary>
    public sealed class ServerLimits
    {
        public long MaxMessageBytes;
        public int MaxSessions;
        public double IdleTimeoutSeconds;
        public int MaxFramesPerControl;

        public MsgValue ToValue()
        {
            return MsgValue.Map().Add("max_message_bytes", MaxMessageBytes).Add("max_sessions", MaxSessions)
                .Add("idle_timeout_s", IdleTimeoutSeconds).Add("max_frames_per_control", MaxFramesPerControl).Build();
        }

        public static ServerLimits FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, "welcome.limits");
            return new ServerLimits
            {
                MaxMessageBytes = fields.Long("max_message_bytes"),
                MaxSessions = fields.Int("max_sessions"),
                IdleTimeoutSeconds = fields.Double("idle_timeout_s"),
                MaxFramesPerControl = fields.Int("max_frames_per_control"),
            };
        }
    }

    /// <summary>
    /// Answers control with `Count` frames numbered from `StartFrame`. Shapes are checked on
    /// decode (every array has Count rows and one joint count), so consumers may index freely.
    /// </summary>
    public sealed class Frames : Message
    {
        public const string TypeName = "frames";
        public override string Type => TypeName;

        public long Seq;
        public double Time;
        public long StartFrame;
        public int Count;
        public string Skill;
        /// <summary>[n, 3] pelvis world position.</summary>
        public FloatArray Root;
        /// <summary>[n, joints, 4] (w, x, y, z): joint 0 world, the others relative to their parent.</summary>
        public FloatArray Rotations;
        /// <summary>[n, joints, 3] world joint positions on the default skeleton.</summary>
        public FloatArray Joints;
        /// <summary>[n, 3] ball centre, world.</summary>
        public FloatArray Ball;
        /// <summary>[n] ball control weight w_b in 0..1 (0: the ball moves by physics).</summary>
        public FloatArray BallControl;
        /// <summary>[n, 6] foot-ground (l_ankle, r_ankle, l_foot, r_foot), then foot-ball (left, right).</summary>
        public FloatArray Contacts;
        /// <summary>Indices (0..n-1) of the frames here that begin a new generation.</summary>
        public int[] Seams;
        /// <summary>The newest generation's trajectories; null before the first generation.</summary>
        public Trajectories Trajectory;
        public Timings Timings;
        /// <summary>Indices (0..n-1) of the frames here that show a new ball (since 1.2); null when none.</summary>
        public int[] NewBalls;

        public const int ContactChannels = 6;

        public int JointCount => Rotations.Shape[1];

        public override MsgValue ToValue()
        {
            return Fields().Add("seq", Seq).Add("time", Time).Add("start_frame", StartFrame).Add("count", Count)
                .Add("skill", Skill).Add("root", Root.ToValue()).Add("rotations", Rotations.ToValue())
                .Add("joints", Joints.ToValue()).Add("ball", Ball.ToValue()).Add("ball_control", BallControl.ToValue())
                .Add("contacts", Contacts.ToValue()).Add("seams", MsgValue.Integers(Seams))
                .Add("trajectory", Trajectory == null ? MsgValue.Nil : Trajectory.ToValue())
                .Add("timings", Timings.ToValue()).AddIfPresent("new_balls", NewBalls == null ? null : MsgValue.Integers(NewBalls))
                .Build();
        }

        public static Frames FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, TypeName);
            var trajectory = fields.Get("trajectory");
            var frames = new Frames
            {
                Seq = fields.Long("seq"),
                Time = fields.Double("time"),
                StartFrame = fields.Long("start_frame"),
                Count = fields.Int("count"),
                Skill = fields.String("skill"),
                Root = fields.Floats("root"),
                Rotations = fields.Floats("rotations"),
                Joints = fields.Floats("joints"),
                Ball = fields.Floats("ball"),
                BallControl = fields.Floats("ball_control"),
                Contacts = fields.Floats("contacts"),
                Seams = fields.Ints("seams"),
                Trajectory = trajectory.IsNil ? null : Trajectories.FromValue(fields.Map("trajectory")),
                Timings = Timings.FromValue(fields.Map("timings")),
                NewBalls = fields.OptionalInts("new_balls"),
            };
            frames.CheckShapes();
            return frames;
        }

        void CheckShapes()
        {
            int n = Count;
            if (n < 0) throw new ProtocolException("frames.count is negative");
            int joints = Rotations.Rank == 3 ? Rotations.Shape[1] : -1;
            RequireShape("root", Root, n, 3);
            RequireShape("rotations", Rotations, n, joints, 4);
            RequireShape("joints", Joints, n, joints, 3);
            RequireShape("ball", Ball, n, 3);
            RequireShape("ball_control", BallControl, n);
            RequireShape("contacts", Contacts, n, ContactChannels);
            CheckIndices("seams", Seams, n);
            if (NewBalls != null) CheckIndices("new_balls", NewBalls, n);
        }

        static void CheckIndices(string name, int[] indices, int n)
        {
            foreach (var index in indices)
            {
                if (index < 0 || index >= n) throw new ProtocolException("frames." + name + ": index " + index + " is outside 0.." + (n - 1));
            }
        }

        static void RequireShape(string field, FloatArray array, params int[] shape)
        {
            if (!array.HasShape(shape))
            {
                throw new ProtocolException("frames." + field + ": shape " + array.ShapeText() + ", expected [" + string.Join(", ", shape) + "]");
            }
        }
    }

    /// <summary>frames.trajectory: rows (x, z, sin h, cos h) in the world frame, row 0 at session frame `Frame`.</summary>
    public sealed class Trajectories
    {
        public const int RowWidth = 4;

        public long Frame;
        public FloatArray Wished, Predicted, Blended;

        public MsgValue ToValue()
        {
            return MsgValue.Map().Add("frame", Frame).Add("wished", Wished.ToValue())
                .Add("predicted", Predicted.ToValue()).Add("blended", Blended.ToValue()).Build();
        }

        public static Trajectories FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, "frames.trajectory");
            var trajectories = new Trajectories
            {
                Frame = fields.Long("frame"),
                Wished = fields.Floats("wished"),
                Predicted = fields.Floats("predicted"),
                Blended = fields.Floats("blended"),
            };
            foreach (var rows in new[] { trajectories.Wished, trajectories.Predicted, trajectories.Blended })
            {
                if (rows.Rank != 2 || rows.Shape[1] != RowWidth)
                {
                    throw new ProtocolException("frames.trajectory: shape " + rows.ShapeText() + ", expected [frames, " + RowWidth + "]");
                }
            }
            return trajectories;
        }
    }

    /// <summary>frames.timings: server time for this reply and model time for this session.</summary>
    public sealed class Timings
    {
        public double TickMs;
        /// <summary>Model time spent on this session's generation in this tick; 0 when none ran.</summary>
        public double ModelMs;
        public int Batch;

        public MsgValue ToValue()
        {
            return MsgValue.Map().Add("tick_ms", TickMs).Add("model_ms", ModelMs).Add("batch", Batch).Build();
        }

        public static Timings FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, "frames.timings");
            return new Timings { TickMs = fields.Double("tick_ms"), ModelMs = fields.Double("model_ms"), Batch = fields.Int("batch") };
        }
    }

    /// <summary>Answers config with every field of the new feel.</summary>
    public sealed class Configured : Message
    {
        public const string TypeName = "configured";
        public override string Type => TypeName;

        public long Seq;
        public MsgValue Feel;

        public override MsgValue ToValue() { return Fields().Add("seq", Seq).Add("feel", Feel).Build(); }

        public static Configured FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, TypeName);
            return new Configured { Seq = fields.Long("seq"), Feel = fields.Map("feel") };
        }
    }

    /// <summary>Answers reset; the next frame is 0.</summary>
    public sealed class Ready : Message
    {
        public const string TypeName = "ready";
        public override string Type => TypeName;

        public long Seq;
        public long Seed;

        public override MsgValue ToValue() { return Fields().Add("seq", Seq).Add("seed", Seed).Build(); }

        public static Ready FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, TypeName);
            return new Ready { Seq = fields.Long("seq"), Seed = fields.Long("seed") };
        }
    }

    /// <summary>Answers ping.</summary>
    public sealed class Pong : Message
    {
        public const string TypeName = "pong";
        public override string Type => TypeName;

        public long Seq;
        public double Time;
        /// <summary>The server's monotonic clock, seconds.</summary>
        public double ServerTime;

        public override MsgValue ToValue() { return Fields().Add("seq", Seq).Add("time", Time).Add("server_time", ServerTime).Build(); }

        public static Pong FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, TypeName);
            return new Pong { Seq = fields.Long("seq"), Time = fields.Double("time"), ServerTime = fields.Double("server_time") };
        }
    }

    /// <summary>A message the server could not act on; `Fatal` means it ended the session.</summary>
    public sealed class ServerError : Message
    {
        public const string TypeName = "error";
        public override string Type => TypeName;

        public string Code;
        public string Text;
        /// <summary>The seq of the message it answers, when the server could read it.</summary>
        public long? Seq;
        public bool Fatal;

        public override MsgValue ToValue()
        {
            return Fields().Add("code", Code).Add("message", Text)
                .Add("seq", Seq.HasValue ? MsgValue.From(Seq.Value) : MsgValue.Nil).Add("fatal", Fatal).Build();
        }

        public static ServerError FromValue(MsgValue value)
        {
            var fields = new MessageFields(value, TypeName);
            var seq = fields.Get("seq");
            return new ServerError
            {
                Code = fields.String("code"),
                Text = fields.String("message"),
                Seq = seq.IsNil ? (long?)null : fields.Long("seq"),
                Fatal = fields.Bool("fatal"),
            };
        }

        public override string ToString() { return Code + ": " + Text; }
    }

    /// <summary>The error codes of PROTOCOL.md section 6.</summary>
    public static class ErrorCodes
    {
        public const string BadMsgpack = "bad_msgpack";
        public const string BadMessage = "bad_message";
        public const string UnknownType = "unknown_type";
        public const string UnknownSkill = "unknown_skill";
        public const string NoSession = "no_session";
        public const string AlreadyOpen = "already_open";
        public const string BadConfig = "bad_config";
        public const string VersionMismatch = "version_mismatch";
        public const string Unauthorized = "unauthorized";
        public const string ServerFull = "server_full";
        public const string TooLarge = "too_large";
        public const string IdleTimeout = "idle_timeout";
        public const string Internal = "internal";
        public const string NotReading = "not_reading";
        public const string ShuttingDown = "shutting_down";
        public const string RateLimited = "rate_limited";
        public const string WorkerFailed = "worker_failed";
    }
}
