"""Criticality labels (step 2): betweenness with smoothing, labelling jobs, their
sharded datasets on disk, and the local / Ray executors that run them."""
