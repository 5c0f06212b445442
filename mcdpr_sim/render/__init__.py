"""Off-screen rendering (EGL or OSMesa): videos and stills of simulation logs."""
