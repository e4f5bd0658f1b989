"""harness: the world that runs and validates mtepp controllers (MuJoCo, wind, safety, files)."""
