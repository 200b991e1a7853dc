"""Linear filters designed in continuous time, discretised once, run per step or in batch.

Used by the washout (``washout_sim.cueing.classical``) and the vestibular models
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
``scipy.signal.lfilter`` uses. Stepping (the compiled kernel :func:`bank_step`, which
:class:`BankStepper` and :meth:`FilterBank.step` call) performs exactly lfilter's
operations in the same order, and :meth:`FilterBank.run` is that kernel over every row
(:func:`bank_run`), so both agree with ``lfilter`` bit for bit (tested). The design
(:func:`bilinear`, :func:`lfilter_zi`) likewise repeats scipy's arithmetic in numpy: the
motion side then never imports ``scipy.signal``, which costs most of a second at start-up
(README, Performance).

Kernel layout (``washout_sim.infra.jit`` convention), for a bank of ``n`` channels of order
``m`` (shorter designs zero-padded):

* ``par`` (:attr:`BankStepper.par`), shape ``(n + 2 n m,)``: ``[0, n)`` the ``b[:, 0]``;
  ``[n, n + n m)`` the ``b[:, 1:]`` row by row (channel ``i``, delay ``k`` at
  ``n + i m + k``); ``[n + n m, n + 2 n m)`` the ``a[:, 1:]`` likewise.
* ``st`` (:attr:`FilterBank.z_flat`), shape ``(n m,)``: the delay elements, ``z[i, k]`` at
  ``i m + k``; :attr:`FilterBank.z` is the ``(n, m)`` view of the same memory.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from washout_sim.infra.jit import njit

__all__ = [
    "ContinuousTF",
    "tustin",
    "bilinear",
    "lfilter_zi",
    "FilterBank",
    "BankStepper",
    "bank_step",
    "bank_run",
]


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
    b, a = bilinear(num, np.asarray(tf.den, dtype=float), fs)
    return np.atleast_1d(b).astype(float), np.atleast_1d(a).astype(float)


def _power(c: np.ndarray, k: int) -> np.ndarray:
    # numpy.polynomial's polypow: repeated convolution, in its order
    if k == 0:
        return np.ones(1)
    p = c
    for _ in range(k - 1):
        p = np.convolve(p, c)
    return p


def bilinear(b: np.ndarray, a: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """The bilinear map ``s = 2 fs (z - 1)/(z + 1)`` of ``b(s)/a(s)``, as scipy computes it.

    ``scipy.signal.bilinear``'s arithmetic in its order (the factor ``2 fs`` split as
    ``sqrt(2 fs)`` between ``z + 1`` and ``z - 1``, powers by repeated convolution, then
    division by the leading denominator coefficient), so the coefficients agree to
    rounding (tested to 1e-15 of the largest); unlike scipy, an all-zero numerator (a
    channel switched off) gives zeros rather than an error, and the numerator keeps its
    length.

    Parameters
    ----------
    b, a : array_like
        Numerator and denominator in descending powers of ``s``; ``a`` not all zero.
    fs : float
        Sample rate of the map, Hz.

    Returns
    -------
    b, a : numpy.ndarray
        Discrete coefficients in descending powers of ``z``, ``a[0] == 1``, both of length
        ``max(len(b), len(a))`` after leading zeros are dropped.
    """
    b = np.trim_zeros(np.atleast_1d(np.asarray(b, dtype=float)), "f")
    a = np.trim_zeros(np.atleast_1d(np.asarray(a, dtype=float)), "f")
    if a.size == 0:
        raise ValueError("denominator must have a non-zero coefficient")
    fac = np.sqrt(fs * 2)
    zp1 = np.array([1.0, 1.0]) / fac  # (z + 1) / fac, ascending powers of z
    zm1 = np.array([-1.0, 1.0]) * fac  # (z - 1) * fac
    n = max(a.size, b.size) - 1

    def substitute(coefs: np.ndarray) -> np.ndarray:
        acc = np.zeros(n + 1)
        for q, c in enumerate(coefs[::-1]):
            term = np.convolve(c * _power(zp1, n - q), _power(zm1, q))
            acc[: term.size] += term
        return acc[::-1]

    num, den = substitute(b), substitute(a)
    return num / den[0], den / den[0]


def lfilter_zi(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Delay-element state of a unit-step steady state, as ``scipy.signal.lfilter_zi``.

    Solves ``(I - A) z = b[1:] - a[1:] b[0]`` with ``A`` the transposed companion matrix
    of ``a``, the same system scipy builds (so the same numbers to rounding).

    Parameters
    ----------
    b, a : array_like
        Discrete coefficients, descending powers of ``z``; ``a[0] != 0`` after leading
        zeros.

    Returns
    -------
    numpy.ndarray, shape ``(max(len(a), len(b)) - 1,)``
    """
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.trim_zeros(np.atleast_1d(np.asarray(a, dtype=float)), "f")
    if a.size == 0:
        raise ValueError("denominator must have a non-zero coefficient")
    if a[0] != 1.0:
        b, a = b / a[0], a / a[0]
    n = max(a.size, b.size)
    a = np.concatenate([a, np.zeros(n - a.size)])
    b = np.concatenate([b, np.zeros(n - b.size)])
    companion = np.zeros((n - 1, n - 1))
    companion[0, :] = -a[1:] / (1.0 * a[0:1])
    companion[np.arange(1, n - 1), np.arange(0, n - 2)] = 1
    return np.linalg.solve(np.eye(n - 1) - companion.T, b[1:] - a[1:] * b[0])


class FilterBank:
    """A bank of independent SISO discrete filters, one per channel.

    Parameters
    ----------
    tfs : sequence of ContinuousTF
        One continuous design per channel; orders may differ (shorter ones are padded).
    dt : float
        Sample time, s.

    Attributes
    ----------
    z : numpy.ndarray, shape ``(n_channels, order)``
        Filter state (delay elements); updated in place, never rebound.
    z_flat : numpy.ndarray, shape ``(n_channels * order,)``
        The same memory, flat: the ``st`` of :func:`bank_step`.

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
        self.z_flat = np.zeros(n * order)
        self.z = self.z_flat.reshape(n, order)  # a view: run() (lfilter zi) and step share it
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
            self.z[i] = lfilter_zi(self.b[i], self.a[i]) * float(u0[i])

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
        u = np.ascontiguousarray(u, dtype=float)
        y = np.empty(u.shape)
        if u.shape[0] == 0:
            return y
        bank_run(self._stepper.par, self.z_flat, u, y)
        return y


@njit
def bank_step(par, st, u, y):
    """Advance a filter bank one sample: lfilter's direct-form-II-transposed recursion.

    Per channel ``i`` (``a[0] = 1``, ``m`` delay elements ``z``)::

        y = z[0] + b[0] u
        z[k] = (b[k+1] u + z[k+1]) - a[k+1] y      (k < m - 1)
        z[m-1] = b[m] u - a[m] y

    which reads only the old state (each ``z[k+1]`` before it is overwritten). These are
    ``scipy.signal.lfilter``'s operations in its order, so stepping equals
    :meth:`FilterBank.run` bit for bit and either may continue from the other's state.

    Parameters
    ----------
    par : numpy.ndarray, shape ``(n + 2 n m,)``
        Coefficients (layout in the module docstring).
    st : numpy.ndarray, shape ``(n m,)``
        Delay elements, updated in place.
    u : numpy.ndarray, shape ``(n,)``
        Input sample.
    y : numpy.ndarray, shape ``(n,)``
        Output, written (must not be ``u``).
    """
    n = u.shape[0]
    m = st.shape[0] // n
    ib = n  # start of b[:, 1:]
    ia = n + n * m  # start of a[:, 1:]
    for i in range(n):
        ui = u[i]
        yi = par[i] * ui
        if m > 0:
            j = i * m
            yi = st[j] + yi
            for k in range(m - 1):
                st[j + k] = (par[ib + j + k] * ui + st[j + k + 1]) - par[ia + j + k] * yi
            k = m - 1
            st[j + k] = par[ib + j + k] * ui - par[ia + j + k] * yi
        y[i] = yi


@njit
def bank_run(par, st, u, y):
    """:func:`bank_step` over every row: ``u`` and ``y`` of shape ``(n_samples, n)``.

    What ``scipy.signal.lfilter`` with ``zi`` does per channel, bit for bit, and the state
    left in ``st`` is the one stepping would leave. The recursion is written out here
    rather than calling :func:`bank_step` on row views ``u[k]``, ``y[k]``: the views and
    the call per sample made the batch form slower than ``lfilter`` (``filters_vs_scipy``
    1.6x in the benchmarks; written out, under 1). The operations are the same, in the
    same order.
    """
    n_samples, n = u.shape
    m = st.shape[0] // n
    ib = n  # start of b[:, 1:]
    ia = n + n * m  # start of a[:, 1:]
    for s in range(n_samples):
        for i in range(n):
            ui = u[s, i]
            yi = par[i] * ui
            if m > 0:
                j = i * m
                yi = st[j] + yi
                for k in range(m - 1):
                    st[j + k] = (par[ib + j + k] * ui + st[j + k + 1]) - par[ia + j + k] * yi
                k = m - 1
                st[j + k] = par[ib + j + k] * ui - par[ia + j + k] * yi
            y[s, i] = yi


class BankStepper:
    """Allocation-free step of an existing :class:`FilterBank` (shares its state).

    A thin holder of the arrays :func:`bank_step` works on: :attr:`par` (the coefficients)
    and the bank's own state :attr:`FilterBank.z_flat`, so stepping and
    :meth:`FilterBank.run` (and ``reset``) act on the same memory.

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
    par : numpy.ndarray, shape ``(n + 2 n m,)``
        Coefficients in :func:`bank_step`'s layout (a copy; the design does not change).
    st : numpy.ndarray, shape ``(n m,)``
        ``bank.z_flat`` itself (not a copy).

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
        self.par = np.concatenate([bank.b[:, 0], bank.b[:, 1:].ravel(), bank.a[:, 1:].ravel()])
        self.st = bank.z_flat

    def step(self) -> np.ndarray:
        """Advance one sample with the input in :attr:`u`.

        Returns
        -------
        numpy.ndarray, shape ``(n_channels,)``
            The output buffer, overwritten by the next step.
        """
        bank_step(self.par, self.st, self.u, self._y)
        return self._y
