"""The tensorcald stream (docs/stream.md): newline-delimited JSON over TCP, one
object a line with a ``class`` member, as typed objects.

    with Stream("127.0.0.1", 4850) as s:
        for line in s:
            if isinstance(line, Tensor):
                print(line.seq, line.tmi, line.G)
            elif isinstance(line, dict):     # a class this client does not know
                print(line["class"])

Every known class is a dataclass whose fields are the members
docs/stream.md lists; members the daemon adds later land in ``extra`` (a dict), so
a newer daemon never breaks an older client. Lines of a class this client does not
know are passed through as the decoded dict.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import socket
from typing import Any, Deque, Dict, Iterator, List, Optional, Union


@dataclasses.dataclass
class Line:
    """Members common to every line: the class name and the members not known."""

    extra: Dict[str, Any] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class Version(Line):
    release: Optional[str] = None
    proto: Optional[int] = None


@dataclasses.dataclass
class Tensor(Line):
    time: Optional[str] = None  # ISO 8601 UTC
    t: Optional[float] = None  # seconds since the stream's first frame
    seq: Optional[int] = None
    b: Optional[List[float]] = None  # centre vector, nT
    tmi: Optional[float] = None  # nT
    G: Optional[List[List[float]]] = None  # 3x3, row i = dBi/d(x, y, z), nT/m
    Bxx: Optional[float] = None
    Bxy: Optional[float] = None
    Bxz: Optional[float] = None
    Byx: Optional[float] = None
    Byy: Optional[float] = None
    Byz: Optional[float] = None
    calibration: Optional[str] = None  # id of the calibration in force ("" for none)
    gap: bool = False
    gap_reason: Optional[str] = None
    # GNSS: present once the daemon has a position source.
    lat: Optional[float] = None
    lon: Optional[float] = None
    alt: Optional[float] = None
    fix: Optional[int] = None
    gnss_age_s: Optional[float] = None


@dataclasses.dataclass
class Tmi(Line):
    time: Optional[str] = None
    field: Optional[float] = None  # nT
    quality: Optional[int] = None


@dataclasses.dataclass
class Status(Line):
    session: Any = None
    calibration: Any = None
    devices: Any = None
    counters: Optional[Dict[str, Any]] = None
    client: Optional[Dict[str, Any]] = None  # this client's sent, dropped, queued
    clients: Optional[int] = None


@dataclasses.dataclass
class Session(Line):
    name: Optional[str] = None
    state: Optional[str] = None
    posture: Optional[int] = None
    of: Optional[int] = None


@dataclasses.dataclass
class Calibration(Line):
    """The CALIBRATION line (the active calibration changed); not the file, which
    is tensorcal.Calibration."""

    id: Optional[str] = None
    method: Optional[str] = None
    verdict: Optional[str] = None
    tmi_rmse_nT: Optional[List[float]] = None


@dataclasses.dataclass
class Dropped(Line):
    lines: Optional[int] = None  # lines this client lost while it lagged


@dataclasses.dataclass
class Error(Line):
    message: Optional[str] = None


@dataclasses.dataclass
class Target(Line):
    """A buried target found (docs/targets.md); a later pass sends it again with
    its id and more passes."""

    id: Optional[int] = None
    time: Optional[str] = None  # ISO 8601 UTC of the closest approach
    depth_m: Optional[float] = None  # below the ground surface
    moment_Am2: Optional[List[float]] = None  # east, north, up
    sigma_east_m: Optional[float] = None
    sigma_north_m: Optional[float] = None
    sigma_depth_m: Optional[float] = None
    snr: Optional[float] = None
    dipolarity: Optional[float] = None  # 0..1: 1 a compact object
    calibration: Optional[str] = None
    lat: Optional[float] = None
    lon: Optional[float] = None
    seq: Optional[int] = None


CLASSES = {
    "VERSION": Version,
    "TENSOR": Tensor,
    "TMI": Tmi,
    "STATUS": Status,
    "SESSION": Session,
    "CALIBRATION": Calibration,
    "DROPPED": Dropped,
    "ERROR": Error,
    "TARGET": Target,
}

Parsed = Union[Line, Dict[str, Any]]


def parse_line(text: Union[str, bytes]) -> Parsed:
    """One stream line as its dataclass, or as a dict for an unknown class.

    Raises ValueError for a line that is not a JSON object with a ``class``."""
    obj = json.loads(text)
    if not isinstance(obj, dict) or not isinstance(obj.get("class"), str):
        raise ValueError(f"not a stream line (a JSON object with a 'class'): {text!r}")
    cls = CLASSES.get(obj["class"])
    if cls is None:
        return obj
    names = {f.name for f in dataclasses.fields(cls)} - {"extra"}
    known = {k: v for k, v in obj.items() if k in names}
    extra = {k: v for k, v in obj.items() if k not in names and k != "class"}
    return cls(extra=extra, **known)


class Stream:
    """A connection to tensorcald's stream; iterating yields parsed lines.

    ``timeout`` (seconds, None: wait for ever) bounds each wait for data; an
    expired wait raises socket.timeout (TimeoutError). Iteration ends when the
    daemon closes the connection."""

    def __init__(self, host: str = "127.0.0.1", port: int = 4850,
                 timeout: Optional[float] = None):
        self._sock = socket.create_connection((host, port), timeout=timeout)
        self._sock.settimeout(timeout)
        self._buf = b""
        self._pending: Deque[Parsed] = collections.deque()
        self._closed = False

    def __enter__(self) -> "Stream":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._sock.close()

    def __iter__(self) -> Iterator[Parsed]:
        return self

    def __next__(self) -> Parsed:
        if self._pending:
            return self._pending.popleft()
        line = self._read_line()
        if line is None:
            raise StopIteration
        return parse_line(line)

    def send(self, command: Dict[str, Any]) -> None:
        """Sends one command object; the daemon answers with a line in the stream
        (an ERROR line for a command it does not know)."""
        self._sock.sendall(json.dumps(command).encode() + b"\n")

    def send_status(self) -> None:
        """Asks for a STATUS line; it arrives in the stream like any other."""
        self.send({"cmd": "status"})

    def status(self) -> Status:
        """Asks for STATUS and returns it; lines that arrive before it are kept
        and still come out of the iteration, in order."""
        self.send_status()
        seen: List[Parsed] = []
        while True:
            line = self._read_line()
            if line is None:
                self._pending.extend(seen)
                raise ConnectionError("the daemon closed the stream before STATUS")
            parsed = parse_line(line)
            if isinstance(parsed, Status):
                self._pending.extend(seen)
                return parsed
            seen.append(parsed)

    def _read_line(self) -> Optional[bytes]:
        while b"\n" not in self._buf:
            if self._closed:
                return None
            chunk = self._sock.recv(65536)
            if not chunk:
                self._closed = True
                rest, self._buf = self._buf.strip(), b""
                return rest or None
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return line if line.strip() else self._read_line()
