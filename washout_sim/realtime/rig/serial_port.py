"""``--send serial:///dev/ttyUSB0?baud=115200``: commands over a serial port (pyserial).

Most hobby rigs are microcontrollers on USB serial; the FlyPT / SimTools strings go over
serial as over UDP (REFERENCE.md, "Rig and simulator wire formats"). The port is 8N1 at
``baud`` (default 115200). A serial line is a byte stream, not datagrams: a packet the OS
takes only in part has its rest written first at the next step, so the rig never sees a
packet cut short; while a rest is still waiting, the next packet is dropped (counted as
refused). At start-up the output's longest packet at its rate is checked against the line:
8N1 carries ``baud / 10`` bytes per second.
"""

from __future__ import annotations

import os
from urllib.parse import parse_qs, urlsplit

from washout_sim.infra.config_error import ConfigError

__all__ = ["SerialSender", "is_serial_url", "parse_serial_url", "BITS_PER_BYTE"]

#: Bits on the line per byte with 8N1: a start bit, 8 data bits, a stop bit.
BITS_PER_BYTE = 10
_BAUD_RANGE = (50, 4_000_000)


def is_serial_url(url: str) -> bool:
    """Whether ``url`` names a serial port."""
    return url.startswith("serial:")


def parse_serial_url(url: str, key: str = "--send") -> tuple[str, int]:
    """``serial:///dev/ttyUSB0?baud=115200`` -> ``(device, baud)``."""
    u = urlsplit(url)
    if u.scheme != "serial" or u.netloc or not u.path or u.fragment:
        raise ConfigError(f"{url!r}: expected serial:///DEVICE[?baud=N]", key=key)
    try:
        q = parse_qs(u.query, keep_blank_values=True, strict_parsing=bool(u.query))
    except ValueError:
        raise ConfigError(f"{url!r}: the query is not key=value", key=key) from None
    extra = [k for k in q if k != "baud"]
    if extra:
        raise ConfigError(f"{url!r}: unknown option {extra[0]!r} (options: baud)", key=key)
    baud = 115200
    if "baud" in q:
        text = q["baud"][-1] if len(q["baud"]) == 1 else ""
        if not (text.isdigit() and len(text) <= 8):
            raise ConfigError(f"{url!r}: baud must be one whole number", key=key)
        baud = int(text)
        lo, hi = _BAUD_RANGE
        if not lo <= baud <= hi:
            raise ConfigError(f"{url!r}: baud {baud} is not within {lo}..{hi}", key=key)
    return u.path, baud


class SerialSender:
    """Packets written to a serial port without ever blocking the loop.

    Parameters
    ----------
    url : str
        ``serial:///DEVICE[?baud=N]``.

    Attributes
    ----------
    sent, failed : int
        Packets written (in full, possibly over two steps) and dropped.
    bytes_per_s : float
        What the line carries.
    """

    def __init__(self, url: str, key: str = "--send") -> None:
        device, baud = parse_serial_url(url, key)
        try:
            import serial  # pyserial
        except ImportError:
            raise ConfigError("serial ports need pyserial (pip install 'pyserial>=3.5,<4')",
                              key=key) from None  # fmt: skip
        self.port = None
        try:
            self.port = serial.Serial(device, baudrate=baud, timeout=0, write_timeout=0)
            self.fd = self.port.fileno()
            os.set_blocking(self.fd, False)  # pyserial's configuration clears O_NONBLOCK
        except (serial.SerialException, OSError, ValueError) as exc:
            self.close()
            raise ConfigError(f"{device}: cannot open: {exc}", key=key) from None
        self.baud = baud
        self.bytes_per_s = baud / BITS_PER_BYTE
        self.sent = 0
        self.failed = 0
        self._rest = b""

    def _write(self, data: bytes) -> bytes:
        """Write what the OS takes now; the rest."""
        try:
            n = os.write(self.fd, data)
        except (BlockingIOError, InterruptedError):
            return data
        return data[n:]

    def send(self, data: bytes) -> bool:
        """Write one packet now; False (and counted) if it was dropped."""
        try:
            if self._rest:
                self._rest = self._write(self._rest)
                if self._rest:
                    self.failed += 1
                    return False
            self._rest = self._write(data)
        except OSError:  # the device went away (a USB adapter pulled): counted, never raised
            self.failed += 1
            return False
        self.sent += 1
        return True

    def drain(self) -> list[bytes]:
        """Bytes the rig sent back (read and dropped: no serial format here reads them)."""
        return []

    def close(self) -> None:
        """Close the port (what is still in the OS's buffer goes out first)."""
        if self.port is not None:
            try:
                self.port.close()
            except OSError:
                pass
            self.port = None
