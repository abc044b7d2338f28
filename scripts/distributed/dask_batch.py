#!/usr/bin/env python3
"""Run `bubblemesh mesh` over a file list on a Dask cluster, one task per shard, and merge
the shards' manifests.

Each task runs the CLI on its own shard (`--shard K/N`) with its own manifest part and
`--resume`, so a task that Dask retries (a worker lost, a node rebooted) skips the files its
earlier attempt finished. Placement and retries are Dask's (`Client.submit(..., retries=)`);
nothing here schedules. The inputs and the output directory must be visible at the same paths
on every worker (a shared file system), as for any batch on a cluster.

    python scripts/distributed/dask_batch.py --local-workers 2 --out out/ models/ -- --relative 1e-3
    python scripts/distributed/dask_batch.py --scheduler tcp://head:8786 --shards 64 --out /shared/out /shared/models

Writes OUT/manifest.jsonl (every file's line, sorted by key; the parts stay in OUT/parts/),
prints a summary, and exits as the CLI does: 0 every file ok, 1 some file failed, 3 some file
degraded and none failed, 2 a usage error.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path


def run_shard(binary, inputs, index, count, out, part, options):
    """One task: shard INDEX of COUNT into OUT, its lines appended to PART. Returns the lines.

    Exit codes 0, 1 and 3 are outcomes (failed and degraded files are in the manifest);
    anything else (a usage error, a signal) raises, so that Dask retries the task."""
    cmd = [binary, "mesh", *inputs, "--shard", f"{index}/{count}", "-o", out,
           "--manifest", part, "--resume", "-q", *options]
    done = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if done.returncode not in (0, 1, 3):
        raise RuntimeError(f"shard {index}/{count}: exit {done.returncode}: {done.stderr[-2000:]}")
    return read_manifest(part)


def read_manifest(path):
    """The lines of a manifest, by input (the last line of an input wins); lines cut short by
    a killed run are skipped, as the CLI's --resume does."""
    lines = {}
    if not os.path.exists(path):
        return lines
    with open(path) as f:
        for text in f:
            try:
                entry = json.loads(text)
            except json.JSONDecodeError:
                continue
            lines[entry["input"]] = entry
    return lines


def merge(parts):
    """Every input's last line over all parts, sorted by key."""
    merged = {}
    for lines in parts:
        merged.update(lines)
    return sorted(merged.values(), key=lambda e: (e["key"], e["input"]))


def write_atomic(path, text):
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def summary(entries, wall):
    by_status = {}
    for e in entries:
        by_status[e["status"]] = by_status.get(e["status"], 0) + 1
    triangles = sum(e["triangles"] for e in entries)
    cpu = sum(e["seconds"]["total"] for e in entries)
    parts = ", ".join(f"{n} {s}" for s, n in sorted(by_status.items()))
    return (f"{len(entries)} files ({parts}), {triangles} triangles, "
            f"{cpu:.1f} s of file time recorded, {wall:.1f} s wall")


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    options = []
    if "--" in argv:
        cut = argv.index("--")
        argv, options = argv[:cut], argv[cut + 1:]
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--scheduler", help="address of a running Dask scheduler")
    where.add_argument("--local-workers", type=int, default=2,
                       help="start a local cluster of this many worker processes (default 2)")
    ap.add_argument("--shards", type=int, help="tasks to split the list into "
                    "(default: 4 per worker)")
    ap.add_argument("--retries", type=int, default=2, help="Dask retries per task (default 2)")
    ap.add_argument("--bubblemesh", default="bubblemesh", help="the bubblemesh executable")
    ap.add_argument("--out", required=True, help="output directory (shared by the workers)")
    ap.add_argument("inputs", nargs="+", help="files or directories, as for bubblemesh mesh")
    args = ap.parse_args(argv)

    from dask.distributed import Client, LocalCluster

    start = time.monotonic()
    if args.scheduler:
        cluster = None
        client = Client(args.scheduler)
    else:
        # Processes, one thread each: every task is a subprocess anyway.
        cluster = LocalCluster(n_workers=args.local_workers, threads_per_worker=1,
                               processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        workers = max(1, len(client.scheduler_info()["workers"]))
        count = args.shards or 4 * workers
        out = os.path.abspath(args.out)
        parts = os.path.join(out, "parts")
        os.makedirs(parts, exist_ok=True)
        binary = os.path.abspath(args.bubblemesh) if os.sep in args.bubblemesh else args.bubblemesh
        inputs = [os.path.abspath(p) for p in args.inputs]
        futures = [
            client.submit(run_shard, binary, inputs, k, count, out,
                          os.path.join(parts, f"part-{k:04d}.jsonl"), options,
                          key=f"bubblemesh-shard-{k}-of-{count}", retries=args.retries, pure=False)
            for k in range(1, count + 1)
        ]
        results = client.gather(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    entries = merge(results)
    write_atomic(os.path.join(out, "manifest.jsonl"),
                 "".join(json.dumps(e, sort_keys=True) + "\n" for e in entries))
    print(summary(entries, time.monotonic() - start))
    statuses = {e["status"] for e in entries}
    return 1 if "failed" in statuses else 3 if "degraded" in statuses else 0


if __name__ == "__main__":
    sys.exit(main())
