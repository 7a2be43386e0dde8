"""The daemon's logging (one JSON object a line, or text) and systemd's sd_notify(3).

Under systemd (``$JOURNAL_STREAM`` set: stderr is the journal) every line starts with its
syslog priority, ``<3>`` error, ``<4>`` warning, ``<6>`` info, ``<7>`` debug, which journald
strips and keeps as PRIORITY= (so ``journalctl -u arrt-mav -p warning`` works). JSON lines also
carry the number as ``priority``.
"""

from __future__ import annotations

import collections
import json
import logging
import math
import os
import socket
import sys
from typing import Any

import numpy as np

log = logging.getLogger("arrt_mav.daemon")


#: syslog priority of each logging level (journald's PRIORITY=).
SYSLOG_PRIORITY = {logging.CRITICAL: 2, logging.ERROR: 3, logging.WARNING: 4, logging.INFO: 6, logging.DEBUG: 7}


def syslog_priority(levelno: int) -> int:
    for level in sorted(SYSLOG_PRIORITY, reverse=True):
        if levelno >= level:
            return SYSLOG_PRIORITY[level]
    return 7


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        doc = {"ts": round(record.created, 3), "level": record.levelname.lower(),
               "priority": syslog_priority(record.levelno), "logger": record.name,
               "event": getattr(record, "event", None) or record.getMessage()}
        extra = getattr(record, "fields", None)
        if extra:
            doc.update(extra)
        elif getattr(record, "event", None) is None:
            doc["event"] = "message"
            doc["message"] = record.getMessage()
        if record.exc_info:
            doc["exception"] = self.formatException(record.exc_info)
        return json.dumps(printable(doc), default=json_default, allow_nan=False)


def finite_or_none(value: Any) -> Any:
    """NaN / inf (e.g. a mission item's "keep the current yaw" param4) as None, for strict JSON."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


def printable(value: Any) -> Any:
    """`value` with NaN / inf floats as the strings "nan", "inf", "-inf" (strict JSON, and what they are)."""
    if isinstance(value, (float, np.floating)) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {k: printable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [printable(v) for v in value]
    return value


def json_default(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


class TextFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        extra = getattr(record, "fields", None) or {}
        kv = " ".join(f"{k}={json.dumps(printable(v), default=json_default)}" for k, v in extra.items())
        return f"{self.formatTime(record, '%H:%M:%S')} {record.levelname:<7} {record.getMessage()} {kv}".rstrip()


class JournalPrefix(logging.Formatter):
    """Another formatter's line with the ``<N>`` syslog priority prefix journald reads."""

    def __init__(self, inner: logging.Formatter) -> None:
        super().__init__()
        self.inner = inner

    def format(self, record: logging.LogRecord) -> str:
        prefix = f"<{syslog_priority(record.levelno)}>"
        return "\n".join(prefix + line for line in self.inner.format(record).splitlines())


def setup_logging(fmt: str, level: str, journal: bool | None = None) -> None:
    """Log to stderr; `journal` (default: $JOURNAL_STREAM is set) adds the syslog priority prefix."""
    handler = logging.StreamHandler(sys.stderr)
    formatter: logging.Formatter = JsonFormatter() if fmt == "json" else TextFormatter()
    if journal if journal is not None else bool(os.environ.get("JOURNAL_STREAM")):
        formatter = JournalPrefix(formatter)
    handler.setFormatter(formatter)
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(getattr(logging, level.upper()))


def event(level: str, name: str, **fields_: Any) -> None:
    log.log(getattr(logging, level.upper()), name, extra={"event": name, "fields": fields_})


class DropReport:
    """One log line per `interval_s` with the counts of frames dropped by why, and only when they
    changed: a flood of dropped frames costs a counter increment each, not a log line each."""

    def __init__(self, name: str, counts: collections.Counter, interval_s: float) -> None:
        self.name = name
        self.counts = counts
        self.interval_s = interval_s
        self._logged: dict[str, int] = {}
        self._last_log_s = -math.inf

    def maybe_log(self, now_s: float, last: Any = None) -> None:
        """Logs the counts if `interval_s` passed since the last line; `last` = the frame just dropped."""
        if now_s - self._last_log_s < self.interval_s or dict(self.counts) == self._logged:
            return
        self._logged = dict(self.counts)
        self._last_log_s = now_s
        extra = {"last_src": list(last.src), "last_message": last.name} if last is not None else {}
        if last is not None and last.peer is not None:
            extra["last_peer"] = f"{last.peer[0]}:{last.peer[1]}"
        event("warning", self.name, **self._logged, **extra)


def route_mavsdk_logs() -> None:
    """MAVSDK's log lines into ours (JSON, with priorities), never raw onto stderr.

    The binding's own ``log_subscribe`` decodes each line as strict UTF-8 and, when that fails
    (a STATUSTEXT or parameter name of random bytes from the link), lets MAVSDK print the line
    raw; so the C callback is registered here with a decoding that replaces bad bytes.
    """
    from mavsdk import LogLevel
    from mavsdk import logging as mavsdk_logging

    levels = {LogLevel.DEBUG: logging.DEBUG, LogLevel.INFO: logging.INFO, LogLevel.WARN: logging.WARNING,
              LogLevel.ERROR: logging.ERROR}
    mlog = logging.getLogger("mavsdk")

    def on_log(level: int, message: bytes | None, file: bytes | None, line: int, _user: Any) -> bool:
        try:
            py_level = levels.get(LogLevel(level), logging.INFO)
            if py_level == logging.INFO:
                py_level = logging.DEBUG  # MAVSDK's info is chatty (every PING, every component)
            if mlog.isEnabledFor(py_level):
                text = (message or b"").decode("utf-8", "replace")
                where = f"{(file or b'').decode('utf-8', 'replace')}:{line}"
                mlog.log(py_level, "mavsdk", extra={"event": "mavsdk", "fields": {"message": text, "where": where}})
        except Exception:  # a logging failure must not make MAVSDK print the raw line
            pass
        return True  # never printed by MAVSDK itself

    callback = mavsdk_logging.LogCallback(on_log)
    mavsdk_logging._log_callback_ref = callback  # kept alive as the binding does
    mavsdk_logging._cmavsdk_lib.mavsdk_log_subscribe(callback, None)


# ------------------------------------------------------------------ systemd


class SdNotify:
    """sd_notify(3) over $NOTIFY_SOCKET; a no-op outside systemd."""

    def __init__(self) -> None:
        self._addr = os.environ.get("NOTIFY_SOCKET")
        self._sock: socket.socket | None = None
        if self._addr:
            if self._addr.startswith("@"):
                self._addr = "\0" + self._addr[1:]
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
            self._sock.setblocking(False)  # a manager not reading must never stall the event loop
        usec = os.environ.get("WATCHDOG_USEC")
        pid = os.environ.get("WATCHDOG_PID")
        self.watchdog_s: float | None = None
        if usec and (pid is None or pid == str(os.getpid())):
            try:
                self.watchdog_s = int(usec) / 1e6
            except ValueError:
                self.watchdog_s = None

    @property
    def enabled(self) -> bool:
        return self._sock is not None

    def notify(self, *lines: str) -> None:
        if self._sock is None:
            return
        try:
            self._sock.sendto("\n".join(lines).encode(), self._addr)
        except BlockingIOError:
            log.debug("sd_notify queue full", extra={"event": "sd_notify_dropped", "fields": {"lines": list(lines)}})
        except OSError as exc:
            event("warning", "sd_notify_failed", error=str(exc))

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


