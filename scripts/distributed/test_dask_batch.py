#!/usr/bin/env python3
"""The Dask driver against a plain run: a local cluster (started here) meshes a corpus in
shards; its merged manifest must equal a single `bubblemesh mesh` process's, file by file
(status, error class, triangles, watertightness, outputs by path below the output directory
and SHA-256). Then one shard's part is cut short, as by a killed task, and the driver run
again: it resumes that shard and the merged manifest is the same.

    .venv/bin/python scripts/distributed/test_dask_batch.py --bubblemesh target/release/bubblemesh DIR [-- OPTIONS]
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import dask_batch  # noqa: E402

SAME = ("status", "error_class", "triangles", "watertight", "size", "sha256", "options")


def comparable(entry, out):
    outputs = sorted((os.path.relpath(o["path"], out), o["sha256"]) for o in entry["outputs"])
    return {**{k: entry[k] for k in SAME}, "outputs": outputs}


def by_key(entries, out):
    return {e["key"]: comparable(e, out) for e in entries}


def main():
    argv = sys.argv[1:]
    options = []
    if "--" in argv:
        cut = argv.index("--")
        argv, options = argv[:cut], argv[cut + 1:]
    ap = argparse.ArgumentParser()
    ap.add_argument("--bubblemesh", required=True)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("corpus")
    args = ap.parse_args(argv)
    binary = os.path.abspath(args.bubblemesh)
    tmp = tempfile.mkdtemp(prefix="bubblemesh-dask-")
    try:
        single_out = os.path.join(tmp, "single")
        single_manifest = os.path.join(tmp, "single.jsonl")
        plain = subprocess.run([binary, "mesh", args.corpus, "-o", single_out, "--manifest",
                                single_manifest, "-q", *options])
        assert plain.returncode in (0, 1, 3), plain
        single = by_key(dask_batch.read_manifest(single_manifest).values(), single_out)
        assert single, "no file in the corpus"

        dist_out = os.path.join(tmp, "dask")
        code = dask_batch.main(["--local-workers", str(args.workers), "--bubblemesh", binary,
                                "--out", dist_out, args.corpus, "--", *options])
        assert code == plain.returncode, (code, plain)
        merged_path = os.path.join(dist_out, "manifest.jsonl")
        with open(merged_path) as f:
            merged_lines = [json.loads(line) for line in f]
        merged = by_key(merged_lines, dist_out)
        assert len(merged_lines) == len(merged), "a file in two shards"
        missing = sorted(set(single) - set(merged))
        extra = sorted(set(merged) - set(single))
        assert not missing and not extra, (missing, extra)
        differ = [k for k in single if single[k] != merged[k]]
        assert not differ, [(k, single[k], merged[k]) for k in differ[:3]]
        print(f"dask: {len(merged)} files, merged manifest equals the single run's")

        # A task killed halfway: its part loses its last line (cut short), its output stays.
        parts = sorted(os.path.join(dist_out, "parts", p)
                       for p in os.listdir(os.path.join(dist_out, "parts")))
        part = max(parts, key=lambda p: len(dask_batch.read_manifest(p)))
        with open(part) as f:
            text = f.read()
        lines = text.splitlines(keepends=True)
        cut = "".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2]
        with open(part, "w") as f:
            f.write(cut)
        code = dask_batch.main(["--local-workers", str(args.workers), "--bubblemesh", binary,
                                "--out", dist_out, args.corpus, "--", *options])
        with open(merged_path) as f:
            again = by_key([json.loads(line) for line in f], dist_out)
        assert again == merged, "the resumed run's manifest differs"
        redone = len(dask_batch.read_manifest(part))
        print(f"dask: resumed after a cut part ({redone} lines in it again), same manifest")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
