"""The run folder (``docs/run_format.md``): atomic writes, the manifest (write, read, reuse),
progress with ETA, checkpoints, and readers of finished runs.

The ground floor beside ``params/``: it imports no other package of the project and is
importable inside YADE.
"""
