"""Pictures of shepherding states: frames, animations, trajectory plots (matplotlib only, no env code)."""
