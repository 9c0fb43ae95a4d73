"""Progress of long work in a log: whole lines now and then, not a bar rewritten in place."""

import io
import subprocess
import sys

from puppy_data.progress import LogProgress, progress_bar


def test_in_a_log_progress_is_whole_lines_with_the_share_done_and_the_time_left():
    out = io.StringIO()
    with LogProgress(200, desc="collect", unit="epoch", every_s=0.0, file=out) as bar:
        bar.update(50)
        bar.set_postfix_str("foil")
        bar.update(150)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("collect: 50/200 epochs (25%), ") and lines[0].endswith(" left")
    assert lines[1].startswith("collect: 200/200 epochs (100%), ") and lines[1].endswith("[foil]")
    assert len(lines) == 3 and lines[2].startswith("collect: 200/200 epochs (100%), ")  # the last, at close
    assert "\r" not in out.getvalue()


def test_work_shorter_than_the_interval_writes_nothing_and_a_failure_adds_no_line():
    out = io.StringIO()
    with LogProgress(10, desc="ingest", unit="run", every_s=3600.0, file=out) as bar:
        bar.update(10)
    assert out.getvalue() == ""
    out = io.StringIO()
    try:
        with LogProgress(10, desc="ingest", unit="run", every_s=0.0, file=out) as bar:
            bar.update(1)
            raise RuntimeError("disk full")
    except RuntimeError:
        pass
    assert len(out.getvalue().splitlines()) == 1  # the error's own line stays the last


def test_without_a_terminal_the_log_form_is_chosen():
    # The tests' stderr may be a terminal; a child's captured stderr is not.
    code = ("from puppy_data.progress import LogProgress, progress_bar\n"
            "assert isinstance(progress_bar(5, desc='x', unit='y'), LogProgress)\n"
            "assert not isinstance(progress_bar(5, desc='x', unit='y', enabled=False), LogProgress)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert progress_bar(5, desc="x", unit="y", enabled=False).disable
