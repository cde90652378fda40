"""The Python layer's overhead on a 45-trial Hartmann-3 ask/tell loop.

Times `vbo run scenarios/hartmann3-vbo.toml` (the loop in Rust: 15 random
and 30 EI trials, each fitted and maximized, fsync'd to the journal, then
the final fit, model.json and selections.csv) against the same loop
through `vbo.Optimizer.from_scenario`, told the run's own costs, writing the
same three files (checked byte for byte). Each side is timed by the wall
clock and by its CPU time (user + system, of the `vbo run` child and of
this process: on a shared machine the CPU time is the steadier figure).
Not a test: run it by hand,

    python benches/python_overhead.py target/release/vbo --repeat 3

with the module installed (`pip install .`, or `maturin develop --release`
for a like-for-like release build).
"""

import argparse
import csv
import resource
import statistics
import subprocess
import tempfile
import time
import tomllib
from pathlib import Path

import vbo

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "scenarios" / "hartmann3-vbo.toml"


def cpu(who: int) -> float:
    """User + system CPU seconds so far of this process or its children."""
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


def once(vbo_bin: Path, seed: int) -> tuple[float, float, float, float]:
    """(Rust wall, Python wall, Rust CPU, Python CPU) seconds of one run each."""
    with tempfile.TemporaryDirectory() as tmp:
        run, mine = Path(tmp) / "run", Path(tmp) / "python"
        start, start_cpu = time.perf_counter(), cpu(resource.RUSAGE_CHILDREN)
        subprocess.run(
            [vbo_bin, "run", SCENARIO, "--seed", str(seed), "--out", run],
            check=True,
            capture_output=True,
        )
        rust = time.perf_counter() - start
        rust_cpu = cpu(resource.RUSAGE_CHILDREN) - start_cpu
        with open(run / "evaluations.csv", newline="") as f:
            costs = [float(row["cost"]) for row in csv.DictReader(f)]
        kappas = tomllib.loads(SCENARIO.read_text())["report"]["kappas"]

        mine.mkdir()
        start, start_cpu = time.perf_counter(), cpu(resource.RUSAGE_SELF)
        opt = vbo.Optimizer.from_scenario(
            SCENARIO, journal=mine / "evaluations.csv", seed=seed
        )
        for cost in costs:
            opt.tell(opt.ask(), cost)
        model = opt.model()
        model.save(mine / "model.json")
        opt.select(kappas, model=model, out=mine / "selections.csv")
        python = time.perf_counter() - start
        python_cpu = cpu(resource.RUSAGE_SELF) - start_cpu

        for name in ("evaluations.csv", "model.json", "selections.csv"):
            assert (run / name).read_bytes() == (mine / name).read_bytes(), name
        return rust, python, rust_cpu, python_cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("vbo_bin", type=Path, nargs="?", default=REPO / "target/release/vbo")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    times = [once(args.vbo_bin.resolve(), args.seed) for _ in range(args.repeat)]
    for i, (rust, python, rust_cpu, python_cpu) in enumerate(times, 1):
        print(
            f"run {i}: wall Rust {rust:.3f} s, Python {python:.3f} s ({python / rust - 1:+.1%}); "
            f"CPU Rust {rust_cpu:.3f} s, Python {python_cpu:.3f} s ({python_cpu / rust_cpu - 1:+.1%})"
        )
    for what, (r, p) in (("wall", (0, 1)), ("CPU", (2, 3))):
        rust = statistics.median(t[r] for t in times)
        python = statistics.median(t[p] for t in times)
        paired = statistics.median(t[p] / t[r] - 1 for t in times)
        print(
            f"median {what}: Rust {rust:.3f} s, Python {python:.3f} s, "
            f"overhead {python / rust - 1:+.1%} (median of the runs' own: {paired:+.1%})"
        )
        rust, python = min(t[r] for t in times), min(t[p] for t in times)
        print(f"fastest {what}: Rust {rust:.3f} s, Python {python:.3f} s, overhead {python / rust - 1:+.1%}")


if __name__ == "__main__":
    main()
