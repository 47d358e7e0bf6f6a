"""Stage 1, plan → reference: plan files, validation, the geometric path, plan generator and
IK, and the TOPP-RA retiming under every limit."""
