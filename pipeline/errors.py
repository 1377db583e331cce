"""The errors the `tallow` command maps to its exit status (a leaf: imports nothing from the project).

Shot and cache problems have their own errors beside their contracts (`pipeline.shot.ShotError`,
`pipeline.cache.CacheError`, both exit status 2).
"""


class BadInput(Exception):
    """Bad input other than the shot: arguments, a frame range, a cache that is missing (exit status 2)."""


class RunFailure(Exception):
    """A failure during the run (exit status 1): the message says frame, particle and term."""


class StageUnavailable(Exception):
    """A stage or benchmark whose implementation is not installed or not built yet (exit status 1)."""
