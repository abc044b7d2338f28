#!/usr/bin/env python3
"""Output snapshot of a bubblemesh binary, to prove a refactoring changes no output.

    python3 scripts/snapshot.py BIN OUTDIR          # mesh everything, write OUTDIR/hashes.tsv
    python3 scripts/snapshot.py --compare A B       # exit 1 unless A/hashes.tsv == B/hashes.tsv

What it runs: every fixture at -t 0.05 to GLB, glTF and OBJ (each with its report), every file
of ../shared/step-corpus and ../shared/step-corpus-2 (where present) at --relative 1e-3 to GLB
with its report, and `info --json` and `metric --json -t 0.05` over the fixtures. Reports are
hashed without their timings (`seconds`), which differ from run to run, and with the output
folder's name replaced; everything else is hashed byte for byte. Standard library only.
"""

import hashlib
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CORPORA = [ROOT.parent / "shared" / "step-corpus", ROOT.parent / "shared" / "step-corpus-2"]


def inputs(folder):
    return sorted(p for p in folder.iterdir() if p.suffix in (".step", ".stp", ".json")
                  and p.name != "MANIFEST.tsv")


def untimed(value):
    """The report with every `seconds` object removed."""
    if isinstance(value, dict):
        return {k: untimed(v) for k, v in value.items() if k != "seconds"}
    if isinstance(value, list):
        return [untimed(v) for v in value]
    return value


def run(binary, args):
    """Runs the binary; returns (exit code, stdout, stderr)."""
    p = subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True)
    return p.returncode, p.stdout, p.stderr


def digest(data):
    return hashlib.sha256(data).hexdigest()


def snapshot(binary, outdir):
    outdir.mkdir(parents=True, exist_ok=True)
    rows = []
    fixtures = inputs(ROOT / "fixtures")
    jobs = [(f, fmt, ["-t", "0.05"]) for f in fixtures for fmt in ("glb", "gltf", "obj")]
    for corpus in CORPORA:
        if corpus.is_dir():
            jobs += [(f, "glb", ["--relative", "1e-3"]) for f in inputs(corpus)]
    for path, fmt, opts in jobs:
        name = f"{path.parent.name}/{path.stem}.{fmt}"
        mesh = outdir / f"{path.parent.name}__{path.stem}.{fmt}"
        report = outdir / f"{path.parent.name}__{path.stem}.{fmt}.json"
        code, _, _ = run(binary, ["mesh", "-q", *opts, path, "-o", mesh, "--report", report])
        mesh_hash = digest(mesh.read_bytes()) if mesh.exists() else "-"
        # The output path names the snapshot's folder: it is said relative to it.
        text = json.dumps(untimed(json.loads(report.read_text())), sort_keys=True)
        text = text.replace(str(outdir), "OUT")
        rows.append((name, str(code), mesh_hash, digest(text.encode())))
        print(name, code, file=sys.stderr)
    for command, extra in (("info", []), ("metric", ["-t", "0.05"])):
        code, stdout, _ = run(binary, [command, "--json", *extra, *fixtures])
        rows.append((f"{command} fixtures", str(code), "-", digest(stdout.encode())))
    (outdir / "hashes.tsv").write_text("".join("\t".join(r) + "\n" for r in rows))


def compare(a, b):
    """Rows by name: which of exit code, output and report differ, and rows in one only."""
    def rows(d):
        return {r[0]: r[1:] for r in (line.split("\t") for line in (d / "hashes.tsv").read_text().splitlines())}
    ra, rb = rows(a), rows(b)
    differ = 0
    for name in sorted(ra.keys() | rb.keys()):
        if name not in ra or name not in rb:
            print(f"{name}: only in {a if name in ra else b}")
            differ += 1
            continue
        what = [k for k, x, y in zip(("exit code", "output", "report"), ra[name], rb[name]) if x != y]
        if what:
            print(f"{name}: {', '.join(what)} differ")
            differ += 1
    print(f"{len(ra)} and {len(rb)} rows, {differ} differ")
    return 1 if differ else 0


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--compare":
        sys.exit(compare(Path(sys.argv[2]), Path(sys.argv[3])))
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    snapshot(Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve())
