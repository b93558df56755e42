"""Errors raised by the physics core."""

from __future__ import annotations


class SimulationError(RuntimeError):
    """The simulation cannot go on: divergence, non-convergence or a non-finite state.

    Attributes
    ----------
    t : float
        Simulation time [s] at which it happened.
    what : str
        What blew up, e.g. ``'segment 17 position'`` or ``'Newton iteration'``.
    """

    def __init__(self, t: float, what: str, detail: str = '') -> None:
        self.t = t
        self.what = what
        self.detail = detail
        msg = f'simulation failed at t = {t:.4f} s: {what}'
        if detail:
            msg += f' ({detail})'
        super().__init__(msg)
