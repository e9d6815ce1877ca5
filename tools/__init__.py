"""The kit's command lines (`python tools/<name>.py --help`); the evaluator, `evaluate_policy` and the zip builder
are also installed as console scripts (see pyproject.toml)."""
