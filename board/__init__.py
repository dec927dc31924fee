"""board package: the leaderboard's entries (schema and storage), submission, verification and rendering."""
