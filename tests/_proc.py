"""Process-tree helpers for the kill tests (Linux /proc; no third-party package)."""

from __future__ import annotations

import os
import time
from pathlib import Path


def children(pid: int) -> dict[int, str]:
    """Direct and indirect children of ``pid``: pid -> command line."""
    table: dict[int, tuple[int, str]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, ValueError, IndexError):
            continue
        table[int(d.name)] = (ppid, cmd)
    out: dict[int, str] = {}
    frontier = [pid]
    while frontier:
        p = frontier.pop()
        for c, (pp, cmd) in table.items():
            if pp == p and c not in out:
                out[c] = cmd
                frontier.append(c)
    return out


def alive(pid: int) -> bool:
    """``pid`` exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def wait_for(predicate, timeout: float, period: float = 0.25) -> bool:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if predicate():
            return True
        time.sleep(period)
    return predicate()


def loky_workers(pid: int) -> list[int]:
    return [c for c, cmd in children(pid).items()
            if "loky" in cmd and "resource_tracker" not in cmd]


def gone(pids: list[int]) -> bool:
    return not any(alive(p) for p in pids)


__all__ = ["children", "alive", "wait_for", "loky_workers", "gone", "os"]
