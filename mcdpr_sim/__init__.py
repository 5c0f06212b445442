"""mcdpr-sim: validation testbed for planar Mobile Cable-Driven Parallel Robots."""
