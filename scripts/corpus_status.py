#!/usr/bin/env python3
"""Every shared STEP corpus meshed by bubblemesh at `--relative 1e-3`, one table: per corpus the
files, how many OpenCASCADE finds valid, and how many come out ok, degraded or failed, closed
bodies watertight, the largest chord ratio and the triangles; then each file that is not ok
with its faces' reasons. Written to docs/benchmarks/corpora.md (linked from docs/validation.md),
so that the table is remade by this script, never by hand. Standard library only.

Usage: python3 scripts/corpus_status.py [--bin target/release/bubblemesh]
           [--markdown docs/benchmarks/corpora.md] [CORPUS_DIR ...]
"""
import argparse
import collections
import csv
import json
import pathlib
import subprocess
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
CORPORA = [ROOT.parent / "shared" / c for c in ("step-corpus", "step-corpus-2", "step-corpus-3")]
# The manifests name OpenCASCADE's verdict on the B-rep differently.
VALID_COLUMNS = ("brep_valid", "occ_valid")


def mesh(binary, corpus):
    """The reports of one corpus meshed at --relative 1e-3 (outputs thrown away)."""
    with tempfile.TemporaryDirectory() as tmp:
        report = pathlib.Path(tmp) / "report.json"
        subprocess.run([binary, "mesh", str(corpus), "-o", str(pathlib.Path(tmp) / "out"), "--relative", "1e-3",
                        "--report", str(report), "-q"], capture_output=True, text=True)
        return json.loads(report.read_text())


def valid_of(row):
    for c in VALID_COLUMNS:
        if c in row:
            return row[c] == "True"
    return True


def tables(binary, corpora):
    summary = ["| corpus | files | valid by OCC | ok | degraded | failed | watertight where closed | "
               "largest chord / E | triangles |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    details = []
    for corpus in corpora:
        manifest = {r["name"]: r for r in csv.DictReader(open(corpus / "MANIFEST.tsv"), delimiter="\t")}
        reports = mesh(binary, corpus)
        status = collections.Counter(r["status"] for r in reports)
        valid = sum(valid_of(manifest.get(pathlib.Path(r["input"]).stem, {})) for r in reports)
        tight = sum(r.get("watertight") is True for r in reports if r["status"] != "failed")
        ratio = max((r.get("chord_ratio") or 0.0) for r in reports)
        tris = sum(r.get("triangles") or 0 for r in reports)
        summary.append(f"| {corpus.name} | {len(reports)} | {valid} | {status['ok']} | {status['degraded']} | "
                       f"{status['failed']} | {tight} of {len(reports) - status['failed']} | {ratio:.3f} | {tris} |")
        for r in reports:
            if r["status"] == "ok":
                continue
            name = pathlib.Path(r["input"]).stem
            reasons = collections.Counter(f["reason"].split(":")[0].split(" exceeds")[0]
                                          for f in r.get("face_reports", []) if f["status"] != "ok")
            why = "; ".join(f"{n} x {k}" for k, n in reasons.most_common(3)) or (r.get("error") or "")[:120]
            details.append(f"| {corpus.name} | {name} | {r['status']} | "
                           f"{'valid' if valid_of(manifest.get(name, {})) else 'invalid'} | {why} |")
    body = "\n".join(summary) + "\n"
    if details:
        body += ("\nFiles not ok (OpenCASCADE's verdict on the B-rep, and the faces' reasons):\n\n"
                 "| corpus | file | status | B-rep | faces not ok |\n|---|---|---|---|---|\n" + "\n".join(details) + "\n")
    return body


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", default=str(ROOT / "target/release/bubblemesh"))
    ap.add_argument("--markdown", help="write the tables here (docs/benchmarks/corpora.md)")
    ap.add_argument("corpora", nargs="*", type=pathlib.Path)
    a = ap.parse_args()
    corpora = [c for c in (a.corpora or CORPORA) if (c / "MANIFEST.tsv").exists()]
    body = tables(a.bin, corpora)
    if a.markdown:
        import benchdoc
        benchdoc.write(a.markdown, "Every corpus at --relative 1e-3", "scripts/corpus_status.py", body)
    print(body, end="")


if __name__ == "__main__":
    main()
