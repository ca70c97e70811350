"""SM^2 teleoperated ORU-exchange world and operator model (paper 001)."""
