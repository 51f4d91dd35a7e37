"""Errors a user can cause, reported in one line with exit status 2."""


class UserError(Exception):
    """Bad input: a wrong file, key or value. The message names what and why."""


def did_you_mean(name: str, candidates) -> str:
    """' (did you mean 'x'?)' for the nearest candidate to a mistyped name, else ''."""
    import difflib
    near = difflib.get_close_matches(str(name), [str(c) for c in candidates], n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""


class SimulationDiverged(RuntimeError):
    """The simulation became non-physical; the message names time and quantity.

    Raised out of ``Simulation.run``, it carries the episode up to that moment as
    ``episode`` (an interrupted run's ``KeyboardInterrupt`` carries it too), so the run
    that ended badly can still be logged and looked at.
    """

    episode = None
