"""A benchmark document: the tables a benchmark script measured, dated, with the machine they
were measured on, written to docs/benchmarks/ so that a rerun never touches the README.
Standard library only."""

import datetime
import os
import pathlib
import platform


def processor():
    """The processor's model name (Linux), else the platform's description."""
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def write(path, title, command, body):
    """Writes `body` (markdown) under a heading that says what wrote it, when and where."""
    head = (f"# {title}\n\nWritten by `{command}` on {datetime.date.today().isoformat()}, "
            f"{processor()}, {os.cpu_count()} cores. Ratios compare figures of one run.\n\n")
    pathlib.Path(path).write_text(head + body.rstrip("\n") + "\n")
