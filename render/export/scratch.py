"""An export's scratch folder beside its outputs: `<prefix><host>-<pid>-<random>/` on the same disk
(renames into place stay atomic). Host and pid in the name tell a killed export's folder from a
running one's, so the next export removes only the former."""

from __future__ import annotations

import os
import re
import socket
import tempfile
from pathlib import Path


def host_tag() -> str:
    """This host's name as the folder names carry it."""
    return re.sub(r"[^A-Za-z0-9.]", "_", socket.gethostname())


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    return True


def scratch_pattern(prefix: str) -> re.Pattern:
    """The names `make_scratch(_, prefix)` gives, with groups `host` and `pid`."""
    return re.compile(rf"^{re.escape(prefix)}(?P<host>[A-Za-z0-9._]+)-(?P<pid>\d+)-[A-Za-z0-9_]+$")


def make_scratch(out_dir: Path, prefix: str) -> Path:
    return Path(tempfile.mkdtemp(prefix=f"{prefix}{host_tag()}-{os.getpid()}-", dir=out_dir))


def belongs_to_a_live_export(match: re.Match) -> bool:
    """A scratch folder (its `scratch_pattern` match) of this process, of a running one on this host,
    or of another host (whose processes cannot be asked)."""
    pid = int(match["pid"])
    return match["host"] != host_tag() or pid == os.getpid() or pid_alive(pid)
