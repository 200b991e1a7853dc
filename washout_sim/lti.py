"""Linear filters designed in continuous time, discretised once, run per step or in batch.

Used by the washout (``washout_sim.washout``) and the vestibular models
(``washout_sim.perception``); it lives beside ``frames`` so that neither of them imports
the other.

Discretisation: Tustin (bilinear) with pre-warping at each filter's characteristic
frequency. Why Tustin rather than zero-order hold: ZOH adds half a sample of delay, which at
120 Hz is 2.4 degrees of phase at 10 rad/s, beyond what the OMCT-style check allows (2
degrees); Tustin adds no delay, maps the stable left half-plane onto the unit disc (a stable
design stays stable at any rate), and with pre-warping its response equals the continuous
one exactly at the warping frequency, while the frequency warp elsewhere is
``(2/T) tan(wT/2) / w - 1``, 0.06 % at 10 rad/s and 120 Hz.

The discrete filters are in direct form II transposed, the same structure that
``scipy.signal.lfilter`` uses. :meth:`FilterBank.run` calls ``lfilter``; stepping
(:class:`BankStepper`, which :meth:`FilterBank.step` uses) performs exactly lfilter's
operations in the same order, vectorised over channels and delay elements, so the two agree
bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import signal

__all__ = ["ContinuousTF", "tustin", "FilterBank", "BankStepper"]


@dataclass(frozen=True)
class ContinuousTF:
    """A continuous SISO transfer function ``num(s)/den(s)``.

    Parameters
    ----------
    num, den : tuple of float
        Polynomial coefficients in descending powers of ``s``; ``len(num) <= len(den)``.
    omega_warp : float
        Frequency (rad/s) at which the Tustin map is made exact; ``0`` means no pre-warp.
    """

    num: tuple[float, ...]
    den: tuple[float, ...]
    omega_warp: float = 0.0

    def __post_init__(self) -> None:
        if len(self.num) > len(self.den):
            raise ValueError("transfer function must be proper (len(num) <= len(den))")
        if not self.den or self.den[0] == 0.0:
            raise ValueError("leading denominator coefficient must be non-zero")

    def freqresp(self, omega: np.ndarray) -> np.ndarray:
        """Complex response ``H(j omega)`` at ``omega`` rad/s."""
        s = 1j * np.asarray(omega, dtype=float)
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def __mul__(self, other: ContinuousTF) -> ContinuousTF:
        return ContinuousTF(
            tuple(np.polymul(self.num, other.num)),
            tuple(np.polymul(self.den, other.den)),
            self.omega_warp or other.omega_warp,
        )


def tustin(tf: ContinuousTF, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Discretise a continuous transfer function by Tustin with pre-warping.

    Parameters
    ----------
    tf : ContinuousTF
    dt : float
        Sample time, s.

    Returns
    -------
    b, a : numpy.ndarray
        Discrete coefficients (``a[0] == 1``), each of length ``len(tf.den)``.
    """
    if not dt > 0.0:
        raise ValueError("dt must be positive")
    fs = 1.0 / dt
    w = tf.omega_warp
    if w > 0.0:
        if w * dt / 2.0 >= math.pi / 2.0:
            raise ValueError(f"warping frequency {w} rad/s is above Nyquist for dt={dt}")
        # bilinear() maps s = 2 fs (z-1)/(z+1); this fs makes it exact at w.
        fs = w / (2.0 * math.tan(w * dt / 2.0))
    num = np.zeros(len(tf.den))
    num[len(tf.den) - len(tf.num) :] = tf.num
    b, a = signal.bilinear(num, np.asarray(tf.den, dtype=float), fs=fs)
    return np.atleast_1d(b).astype(float), np.atleast_1d(a).astype(float)


class FilterBank:
    """A bank of independent SISO discrete filters, one per channel.

    Parameters
    ----------
    tfs : sequence of ContinuousTF
        One continuous design per channel; orders may differ (shorter ones are padded).
    dt : float
        Sample time, s.

    Notes
    -----
    :meth:`step` updates preallocated state in place and writes into a preallocated output,
    so the online loop allocates no arrays. :meth:`run` filters whole arrays from the
    current state and leaves the bank in the state stepping would have left it.

    Examples
    --------
    >>> hp = ContinuousTF((1.0, 0.0), (1.0, 1.0), omega_warp=1.0)  # s/(s+1)
    >>> bank = FilterBank([hp], dt=0.01)
    >>> y = bank.run(np.ones((500, 1)))
    >>> bool(abs(y[-1, 0]) < 0.01)  # a high-pass washes a step out
    True
    """

    def __init__(self, tfs: Sequence[ContinuousTF], dt: float) -> None:
        self.tfs = tuple(tfs)
        self.dt = float(dt)
        order = max(len(tf.den) for tf in self.tfs) - 1
        n = len(self.tfs)
        self.b = np.zeros((n, order + 1))
        self.a = np.zeros((n, order + 1))
        for i, tf in enumerate(self.tfs):
            b, a = tustin(tf, self.dt)
            self.b[i, : len(b)] = b
            self.a[i, : len(a)] = a
        self.order = order
        self.z = np.zeros((n, order))
        self._stepper = BankStepper(self)

    @property
    def n_channels(self) -> int:
        """Number of channels."""
        return self.b.shape[0]

    def reset(self, u0: np.ndarray | None = None) -> None:
        """Reset the state: to zero, or to the steady state for a constant input ``u0``."""
        self.z[:] = 0.0
        if u0 is None or self.order == 0:
            return
        for i in range(self.n_channels):
            self.z[i] = signal.lfilter_zi(self.b[i], self.a[i]) * float(u0[i])

    def step(self, u: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Advance one sample.

        Parameters
        ----------
        u : numpy.ndarray, shape ``(n_channels,)``
        out : numpy.ndarray, optional
            Where to write the output; by default an internal buffer (overwritten next step).

        Returns
        -------
        numpy.ndarray, shape ``(n_channels,)``
        """
        st = self._stepper
        st.u[:] = u
        y = st.step()
        if out is None:
            return y
        out[:] = y
        return out

    def run(self, u: np.ndarray) -> np.ndarray:
        """Filter a whole array from the current state (and advance the state).

        Parameters
        ----------
        u : numpy.ndarray, shape ``(n, n_channels)``

        Returns
        -------
        numpy.ndarray, shape ``(n, n_channels)``
        """
        u = np.asarray(u, dtype=float)
        # Fortran order: each channel is one contiguous column for lfilter to write into.
        y = np.empty(u.shape, order="F")
        if u.shape[0] == 0:  # lfilter's final state is undefined for empty input
            return y
        for i in range(self.n_channels):
            if self.order == 0:
                y[:, i] = self.b[i, 0] * u[:, i]
                continue
            y[:, i], self.z[i] = signal.lfilter(self.b[i], self.a[i], u[:, i], zi=self.z[i])
        return y


class BankStepper:
    """Allocation-free step of an existing :class:`FilterBank` (shares its state).

    The direct-form-II-transposed recursion (``a[0] = 1``)

        y = z[0] + b[0] u
        z[i] = (z[i+1] + b[i+1] u) - a[i+1] y          (z[order] = 0)

    reads only the old state, so all delay elements of all channels are updated at once:
    six numpy calls for any order instead of ``2 + 4 order``. The operations and their order
    are exactly ``scipy.signal.lfilter``'s, so stepping and :meth:`FilterBank.run` agree bit
    for bit, and either may continue from the other's state.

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
