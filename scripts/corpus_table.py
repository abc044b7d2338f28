#!/usr/bin/env python3
"""Markdown table of `bubblemesh info` on the STEP corpus against OpenCASCADE's reading
(../shared/step-corpus/MANIFEST.tsv): faces, bodies, warnings, errors. Standard library only.

Usage: python3 scripts/corpus_table.py [--bin target/release/bubblemesh] [CORPUS_DIR]
"""
import argparse
import csv
import json
import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parent.parent


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=str(ROOT / "target/release/bubblemesh"))
    ap.add_argument("corpus", nargs="?", default=str(ROOT / "../shared/step-corpus"))
    a = ap.parse_args()
    corpus = pathlib.Path(a.corpus)
    man = {r["name"]: r for r in csv.DictReader(open(corpus / "MANIFEST.tsv"), delimiter="\t")}
    out = subprocess.run([a.bin, "info", "--json", str(corpus)], capture_output=True, text=True)
    reports = json.loads(out.stdout)
    print("| file | CAD system | faces (bubblemesh / OCC) | bodies / OCC solids | poles | synthetic edges | warnings | errors |")
    print("|---|---|---|---|---|---|---|---|")
    same = 0
    for r in reports:
        name = pathlib.Path(r["input"]).stem
        m = man[name]
        mark = "=" if r["faces"] == int(m["faces"]) else "≠"
        same += mark == "="
        print(f"| {name} | {m['cad_system'].split('(')[0].strip()} | {r['faces']} / {m['faces']} {mark} | {len(r['bodies'])} / {m['solids']} | "
              f"{r['poles']} | {r['edges_synthetic']} | {len(r['warnings'])} | {len(r['errors'])} |")
    print(f"\n{same} of {len(reports)} files: the same face count as OpenCASCADE.")


if __name__ == "__main__":
    main()
