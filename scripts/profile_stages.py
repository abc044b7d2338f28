#!/usr/bin/env python3
"""Where bubblemesh's time goes, file by file: `perf record` with DWARF call graphs on one
thread, each sample charged to the innermost pipeline step on its stack (issue 34: "profile
before and after each step, and keep what the profile says in the benchmark documents").

    python3 scripts/profile_stages.py [--bin BIN] [--relative 1e-3] [--markdown OUT.md] FILE...

A sample's step is the innermost of `STEPS` (function-name fragments, most specific first)
on its stack; one with none of them counts as `other`. The leaf column names the three
functions most samples end in (where the step spends its time). Needs `perf` (Linux) and a
release binary with debug line tables off or on (symbols are enough). Standard library only.
"""
import argparse
import collections
import os
import pathlib
import re
import subprocess
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

# (step, fragments): the first step whose fragment is on a sample's stack, innermost frame
# first, takes the sample. Order matters where one step calls another's code.
STEPS = [
    ("edges: chord control", ["edges::refine_chords", "edges::refine_against_surfaces"]),
    ("edges: relaxation", ["edges::relax", "edges::control_population"]),
    ("edges: metric field", ["EdgeField::new"]),
    ("edges: other", ["edges::pack_edge", "edge_stage"]),
    ("faces: refinement", ["mesh::refine::"]),
    ("faces: packing", ["faces::pack_face", "mesh::bubble::"]),
    ("faces: triangulation", ["mesh::delaunay::", "spade::"]),
    ("faces: other", ["tessellate::mesh_face", "tessellate::face_stage"]),
    ("metric: grids", ["FaceMetric::new"]),
    ("metric: estimates", ["bubbles_estimate", "unpadded_boundaries"]),
    ("metric: other", ["metric_stage"]),
    ("conforming", ["conform"]),
    ("read: loops", ["build_face_loops", "model::loops::"]),
    ("read: parse and decode", ["io::step", "io::patch", "read_model"]),
    ("assembly and export", ["mesh::assemble::", "export::"]),
]


def step_of(frames):
    for frame in frames:
        for step, fragments in STEPS:
            if any(f in frame for f in fragments):
                return step
    return "other"


def profile(binary, path, relative, freq):
    """{step: samples} and {step: Counter(leaf function)} of one run on one thread."""
    with tempfile.TemporaryDirectory() as tmp:
        data = pathlib.Path(tmp) / "perf.data"
        out = pathlib.Path(tmp) / "out.glb"
        subprocess.run(["perf", "record", "-q", "-F", str(freq), "--call-graph", "dwarf,32768", "-o", str(data),
                        binary, "mesh", str(path), "-o", str(out), "--relative", repr(relative), "-q",
                        "--allow-degraded", "--threads", "1"],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        script = subprocess.run(["perf", "script", "-i", str(data), "-F", "ip,sym"],
                                capture_output=True, text=True, check=True).stdout
    steps, leaves = collections.Counter(), collections.defaultdict(collections.Counter)
    for block in script.split("\n\n"):
        frames = [re.sub(r"^\s*[0-9a-f]+\s+", "", line).strip() for line in block.strip().splitlines()]
        frames = [f for f in frames if f]
        if not frames:
            continue
        step = step_of(frames)
        steps[step] += 1
        leaves[step][re.sub(r"::\{\{closure\}\}.*|::h[0-9a-f]{16}$", "", frames[0])[:60]] += 1
    return steps, leaves


def table(results):
    order = [s for s, _ in STEPS] + ["other"]
    lines = ["| step | " + " | ".join(pathlib.Path(p).stem for p, _, _ in results) + " | all | where (all files) |",
             "|---|" + "---:|" * (len(results) + 1) + "---|"]
    total = collections.Counter()
    leaves = collections.defaultdict(collections.Counter)
    for _, steps, leaf in results:
        total.update(steps)
        for k, c in leaf.items():
            leaves[k].update(c)
    grand = sum(total.values()) or 1
    for step in order:
        if not total[step]:
            continue
        cells = []
        for _, steps, _ in results:
            n = sum(steps.values()) or 1
            cells.append(f"{100 * steps[step] / n:.1f}%")
        top = ", ".join(f"`{name}` {100 * c / total[step]:.0f}%" for name, c in leaves[step].most_common(3))
        lines.append(f"| {step} | " + " | ".join(cells) + f" | {100 * total[step] / grand:.1f}% | {top} |")
    lines.append("| samples | " + " | ".join(str(sum(s.values())) for _, s, _ in results) + f" | {grand} | |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--bin", default=str(ROOT / "target" / "release" / "bubblemesh"))
    ap.add_argument("--relative", type=float, default=1e-3)
    ap.add_argument("--freq", type=int, default=400, help="samples per second (default 400)")
    ap.add_argument("--markdown", help="write the table here (docs/benchmarks/profile.md)")
    args = ap.parse_args(argv)
    results = []
    for f in args.files:
        steps, leaves = profile(args.bin, f, args.relative, args.freq)
        results.append((f, steps, leaves))
        print(f"{f}: {sum(steps.values())} samples", file=sys.stderr)
    body = ("Per file, the share of its samples (one thread, `--relative "
            f"{args.relative:g}`) charged to each step: the innermost step on the sample's stack.\n\n"
            + table(results))
    if args.markdown:
        import benchdoc
        benchdoc.write(args.markdown, "Profile by pipeline step",
                       "scripts/profile_stages.py " + " ".join(os.path.relpath(f, ROOT) for f in args.files), body)
    print(body, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
