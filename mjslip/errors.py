"""Errors a user can cause, reported in one line with exit status 2."""


class UserError(Exception):
    """Bad input: a wrong file, key or value. The message names what and why."""


class SimulationDiverged(RuntimeError):
    """The simulation became non-physical; the message names time and quantity."""
