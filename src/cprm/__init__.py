"""cprm: Learned Critical Probabilistic Roadmaps (Ichter et al., ICRA 2020)."""

__version__ = "0.1.0"
