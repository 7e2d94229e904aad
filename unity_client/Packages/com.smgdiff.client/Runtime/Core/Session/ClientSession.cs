using System;
using SMGDiff.Core.Control;
using SMGDiff.Core.Playback;
using SMGDiff.Core.Protocol;

namespace SMGDiff.Core.Session
{
    /// <summary>
    /// Everything a playing client does between the connection and the screen, free of the
    /// engine: turns the server's messages into a pose to show (convert, inertialize, buffer)
    /// and each render frame's device state into the control to send. The Unity component only
    /// moves messages between this and a ServerConnection.
    /// </summary>
    public sealed class ClientSession
    {
        ControlMapper mapper;
        Inertializer inertializer;
        bool newBallWanted;     // pressed, not yet sent: it rides on the next control sent

        public ClientSession(ControlMappingSettings mapping)
        {
            Mapping = mapping;
        }

        /// <summary>How devices map to input; read on every Tick, so it may be swapped while playing.</summary>
        public ControlMappingSettings Mapping { get; set; }

        /// <summary>Frames kept queued beyond the one on screen (see PlaybackBuffer.LeadFrames).</summary>
        public int LeadFrames { get; set; } = 2;

        /// <summary>Seconds until a seam's offset has halved (see Inertializer); 0 switches it off.</summary>
        public double InertializationHalflife { get; set; } = 0.12;

        public FeelSync Feel { get; } = new FeelSync();

        /// <summary>The latest welcome; null before the first.</summary>
        public Welcome Welcome { get; private set; }

        public Skeleton Skeleton { get; private set; }

        /// <summary>The session's skills and how each is played (welcome.skill_table); null before the first welcome.</summary>
        public SkillTable Skills { get; private set; }
        public PlaybackBuffer Buffer { get; private set; }

        /// <summary>The pose on screen this frame (valid when HasPose).</summary>
        public PoseFrame Pose { get; private set; }
        public bool HasPose { get; private set; }

        /// <summary>The input of the latest Tick.</summary>
        public ControlInput Input { get; private set; }
        public bool OffBall => mapper != null && mapper.OffBall;

        /// <summary>The newest generation's trajectories; null before the first.</summary>
        public TrajectoryPath Wished { get; private set; }
        public TrajectoryPath Predicted { get; private set; }
        public TrajectoryPath Blended { get; private set; }

        public Timings LatestTimings { get; private set; }

        /// <summary>The latest error the server sent; null when there was none.</summary>
        public ServerError LatestError { get; private set; }

        /// <summary>Raised when a welcome starts a new session (a new skeleton, frames from 0): views rebuild.</summary>
        public event Action<ClientSession> SessionStarted;

        public void Receive(Message message)
        {
            Feel.Receive(message);
            if (message is Welcome welcome) Opened(welcome);
            else if (message is Frames frames) Take(frames);
            else if (message is Ready)
            {
                Buffer?.Clear();
                inertializer?.Reset();
                HasPose = false;
            }
            else if (message is ServerError error) LatestError = error;
        }

        /// <summary>
        /// One render frame of `seconds`: maps the devices, moves the playhead, samples the pose.
        /// Returns the control to send now (it asks for the frames the buffer wants), or null
        /// when no frames are wanted: the input then rides on the next one, at most a frame later.
        /// </summary>
        public ControlMessage Tick(DeviceState devices, double seconds)
        {
            if (Welcome == null) return null;
            mapper.Settings = Mapping;
            Input = mapper.Update(devices, (float)seconds);
            inertializer.HalflifeSeconds = InertializationHalflife;
            Buffer.LeadFrames = LeadFrames;
            Buffer.Advance(seconds);
            HasPose = Buffer.Sample(Pose);

            newBallWanted |= Input.NewBall;
            int wanted = Buffer.FramesWanted(Welcome.Limits.MaxFramesPerControl);
            if (wanted == 0) return null;
            return new ControlMessage
            {
                DirectionX = Input.Direction.X,
                DirectionZ = Input.Direction.Y,
                Intensity = Input.Intensity,
                Skill = Input.Skill,
                Frames = wanted,
                NewBall = newBallWanted ? true : (bool?)null,
            };
        }

        /// <summary>The connection took `control`: its frames are on their way (and its new ball).</summary>
        public void Sent(ControlMessage control)
        {
            Buffer.NoteRequested(control.Frames ?? 1);
            if (control.NewBall == true) newBallWanted = false;
        }

        void Opened(Welcome welcome)
        {
            bool continues = welcome.Resumed && Welcome != null;
            Welcome = welcome;
            if (continues)
            {
                // The old connection's requests died with it; the session's frames go on.
                Buffer.ForgetRequests();
                return;
            }
            Skeleton = Skeleton.FromWelcome(welcome);
            Skills = SkillTable.FromWelcome(welcome);
            mapper = new ControlMapper(Mapping, Skills);
            inertializer = new Inertializer(welcome.Fps, welcome.JointCount, InertializationHalflife);
            Buffer = new PlaybackBuffer(welcome.Fps, LeadFrames);
            newBallWanted = false;
            Pose = new PoseFrame(welcome.JointCount);
            HasPose = false;
            Wished = Predicted = Blended = null;
            SessionStarted?.Invoke(this);
        }

        void Take(Frames frames)
        {
            if (Buffer == null) return;
            foreach (PoseFrame frame in FrameConversion.ToUnity(frames))
            {
                inertializer.Process(frame);
                Buffer.Add(frame);
            }
            LatestTimings = frames.Timings;
            if (frames.Trajectory == null) return;
            Wished = TrajectoryPath.FromServer(frames.Trajectory.Frame, frames.Trajectory.Wished);
            Predicted = TrajectoryPath.FromServer(frames.Trajectory.Frame, frames.Trajectory.Predicted);
            Blended = TrajectoryPath.FromServer(frames.Trajectory.Frame, frames.Trajectory.Blended);
        }
    }
}
