"""Run logs: MCAP files Foxglove opens, their format, scene and reader."""
