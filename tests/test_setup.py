"""scripts/setup, the first of the README's two commands."""

import shutil
import subprocess
from pathlib import Path

import pytest

SETUP = Path(__file__).resolve().parents[1] / "scripts" / "setup"


@pytest.mark.parametrize("args, needed", [((), "main lock needs about 1 GB"), (("test",), "test lock needs about 7 GB")])
def test_a_disk_too_full_for_the_venv_is_one_line_before_anything_is_touched(args, needed, tmp_path):
    repo = tmp_path / "repo"
    (repo / "scripts").mkdir(parents=True)
    shutil.copy(SETUP, repo / "scripts" / "setup")
    (repo / ".venv").mkdir()
    (repo / ".venv" / "kept").write_bytes(b"x" * 100_000)
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    # df as POSIX prints it (-P, 1024-byte blocks), with 200 MB available
    (bin_ / "df").write_text("#!/bin/sh\necho 'Filesystem 1024-blocks Used Available Capacity Mounted on'\n"
                             "echo '/dev/x 1000000 800000 200000 80% /'\n")
    (bin_ / "df").chmod(0o755)
    env = {"PATH": f"{bin_}:/usr/bin:/bin"}
    result = subprocess.run(["bash", str(repo / "scripts" / "setup"), *args], env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert result.stderr.count("\n") == 1
    assert result.stderr.startswith(f"setup: {repo}: 0.2 GB free (.venv's own space included), the ")
    assert needed in result.stderr
    assert (repo / ".venv" / "kept").read_bytes() == b"x" * 100_000  # the old venv is not removed
