"""Stage 2, the closed loop: the kinodynamic plant, scenarios and their runtime, the loop
that steps a controller against the plant, and the tracking metrics."""
