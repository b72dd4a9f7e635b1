"""The benchmark (step 5): presets, held-out problems, the runner, statistics, plots
and OMPL benchmark logs."""
