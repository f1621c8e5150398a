"""Reads criterion's console reports for the bench-*-vs-torch scripts."""
import re

# Throughput units criterion prints, in elements or bytes per second.
UNIT = {"elem/s": 1, "Kelem/s": 1e3, "Melem/s": 1e6, "MiB/s": 2**20, "GiB/s": 2**30}


def measurements(path):
    """criterion's report: a name line, then `time: [lo mid hi]` and `thrpt: [lo mid hi]`.

    Returns {name: {"time": (mid, unit), "thrpt": (mid, unit)}}."""
    name, found = None, {}
    for line in open(path):
        m = re.match(r"^(\S.*?)\s*(time:.*)?$", line)
        if m and not line.startswith(("Benchmarking", "Found", "  ")):
            name = m.group(1)
        # (The "change:" block repeats time: / thrpt: in percent; its values do not parse.)
        t = re.search(r"(time|thrpt):\s+\[\S+\s+\S+\s+([0-9.]+)\s+([A-Za-z/µ]+)", line)
        if name and t:
            found.setdefault(name, {}).setdefault(t.group(1), (float(t.group(2)), t.group(3)))
    return found
