"""Each benchmark case in a fresh process: its peak memory and timings are its own."""

import json
import subprocess
import sys


def run_each(script, specs, report):
    """Run ``script --one SPEC`` for every spec (a dict with a ``label``); each prints its row
    as JSON on its last line.  ``report(row)`` is called as each finishes; a case that fails
    is reported by label and left out.  Returns the rows."""
    rows = []
    for spec in specs:
        out = subprocess.run([sys.executable, script, "--one", json.dumps(spec)], capture_output=True, text=True)
        if out.returncode:
            print(f"{spec['label']}: failed: {out.stderr.strip().splitlines()[-1:]}", flush=True)
            continue
        row = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(row)
        report(row)
    return rows
