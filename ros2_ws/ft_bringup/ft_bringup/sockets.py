"""The IP sockets a process holds, from /proc (Linux): what the loopback-only test checks."""

from __future__ import annotations

import os
import socket
import struct
from pathlib import Path


def _inodes(pid: int) -> set[int]:
    out = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            out.add(int(target[8:-1]))
    return out


def _addr(hex_addr: str) -> str:
    ip, _port = hex_addr.split(":")
    raw = bytes.fromhex(ip)
    if len(raw) == 4:
        return socket.inet_ntop(socket.AF_INET, struct.pack("<I", int(ip, 16)))
    words = struct.unpack("<4I", raw)
    return socket.inet_ntop(socket.AF_INET6, struct.pack(">4I", *words))


def ip_sockets(pid: int) -> list[tuple[str, str, int]]:
    """(protocol, local address, port) of every UDP/TCP socket (v4 and v6) of process ``pid``."""
    inodes = _inodes(pid)
    out = []
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        path = Path(f"/proc/{pid}/net/{proto}")
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            parts = line.split()
            if int(parts[9]) in inodes:
                ip, port = parts[1].split(":")
                out.append((proto, _addr(parts[1]), int(port, 16)))
    return out


def exposed(pid: int) -> list[tuple[str, str, int]]:
    """The sockets of ``pid`` bound to anything but a loopback address."""
    return [s for s in ip_sockets(pid) if not (s[1].startswith("127.") or s[1] == "::1")]
