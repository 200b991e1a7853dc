"""Allocation-free stepping of a :class:`~washout_sim.lti.FilterBank`, vectorised over order.

``FilterBank.step`` advances its direct-form-II-transposed state one delay element at a
time, ``2 + 4 * order`` small numpy calls; at about 1 us each that is most of the washout's
per-step budget. The recursion (``a[0] = 1``)

    y = z[0] + b[0] u
    z[i] = (z[i+1] + b[i+1] u) - a[i+1] y          (z[order] = 0)

reads only the old state, so all delay elements of all channels can be updated at once: six
numpy calls for any order. The operations and their order are exactly those of
``scipy.signal.lfilter`` (and of ``FilterBank.step``), so results agree bit for bit with
``FilterBank.run``. The stepper updates the bank's own ``z`` in place, so ``run`` continues
from a stepped state and vice versa.
"""

from __future__ import annotations

import numpy as np

from washout_sim.lti import FilterBank

__all__ = ["BankStepper"]


class BankStepper:
    """Fast ``step`` for an existing :class:`FilterBank` (shares its state).

    Parameters
    ----------
    bank : FilterBank
    out : numpy.ndarray, shape ``(n_channels,)``, optional
        Output buffer that :meth:`step` writes (e.g. a view into a larger buffer); by
        default an internal one.

    Attributes
    ----------
    u : numpy.ndarray, shape ``(n_channels,)``
        Input buffer: write the sample here, then call :meth:`step`.

    Examples
    --------
    >>> from washout_sim.lti import ContinuousTF
    >>> bank = FilterBank([ContinuousTF((1.0, 0.0), (1.0, 1.0), 1.0)], dt=0.01)
    >>> stepper = BankStepper(bank)
    >>> stepper.u[0] = 1.0
    >>> bool(stepper.step()[0] == bank.b[0, 0])
    True
    """

    def __init__(self, bank: FilterBank, out: np.ndarray | None = None) -> None:
        self.bank = bank
        n, order = bank.z.shape
        self.order = order
        self.u = np.zeros(n)
        self._y = np.zeros(n) if out is None else out
        if self._y.shape != (n,):
            raise ValueError(f"out must have shape ({n},), got {self._y.shape}")
        self._b0 = bank.b[:, 0].copy()
        self._bt = bank.b[:, 1:].copy()
        self._at = bank.a[:, 1:].copy()
        self._u_col = self.u[:, None]
        self._y_col = self._y[:, None]
        self._t1 = np.zeros((n, order))
        self._t2 = np.zeros((n, order))
        self._t1_head = self._t1[:, :-1]
        self._z = bank.z
        self._z_head = bank.z[:, 0]
        self._z_tail = bank.z[:, 1:]

    def step(self) -> np.ndarray:
        """Advance one sample with the input in :attr:`u`.

        Returns
        -------
        numpy.ndarray, shape ``(n_channels,)``
            The output buffer, overwritten by the next step.
        """
        y = self._y
        np.multiply(self._b0, self.u, out=y)
        if self.order:
            np.add(self._z_head, y, out=y)
            np.multiply(self._bt, self._u_col, out=self._t1)
            np.add(self._t1_head, self._z_tail, out=self._t1_head)
            np.multiply(self._at, self._y_col, out=self._t2)
            np.subtract(self._t1, self._t2, out=self._z)
        return y
