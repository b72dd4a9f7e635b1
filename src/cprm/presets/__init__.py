"""Per-experiment presets: one TOML file per paper experiment (see ``cprm.preset``)."""
