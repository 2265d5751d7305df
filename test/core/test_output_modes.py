"""Outputs written atomically get an ordinary file's permissions (mkstemp's temporary file is 0600): a new
file 0666 less the umask, a replaced file keeps its mode."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

from pedirl_ros.core.textfile import write_text_atomic


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_new_output_follows_the_umask_and_a_replaced_one_keeps_its_mode(tmp_path: Path) -> None:
    # in a child process, so the umask set for the check is nobody else's
    script = ("import os, sys; os.umask(0o027); from pedirl_ros.core.textfile import write_text_atomic; "
              "write_text_atomic(sys.argv[1], 'x')")
    new = tmp_path / "new.txt"
    subprocess.run([sys.executable, "-c", script, str(new)], check=True)
    assert _mode(new) == 0o640
    kept = tmp_path / "kept.txt"
    kept.write_text("old")
    os.chmod(kept, 0o604)
    write_text_atomic(kept, "new")
    assert kept.read_text() == "new" and _mode(kept) == 0o604

