"""The 2021 API around our tasks, for entries written against the 2021 evaluator (old `gym`, 4-tuple `step`).

Nothing here is imported by `import maniskill2021`: the evaluator installs it (`imports.install_2021_imports`)
just before it imports a 2021 entry, so only that process pays for `gym`.
"""
