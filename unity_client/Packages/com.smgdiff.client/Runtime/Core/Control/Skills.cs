namespace SMGDiff.Core.Control
{
    /// <summary>
    /// The skill names the client's buttons ask for. The server's `welcome.skills` is the truth:
    /// the mapper only asks for names found there.
    /// </summary>
    public static class Skills
    {
        public const string Dribble = "dribble";
        public const string Trick = "trick";
        public const string Shoot = "shoot";
        public const string Stand = "stand";
        public const string Celebrate = "celebrate";
        public const string Move = "move";
    }
}
