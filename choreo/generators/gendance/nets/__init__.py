"""Neural network modules of the GenDance model (paper section 4)."""
