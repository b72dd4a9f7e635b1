"""Learning criticality (step 3): presets, features, networks, checkpoints, training,
evaluation and regenerating the shipped models."""
