"""The overhead of a Python call over the core's own time for the same solve.

For grid worlds of several sizes: the median time of `Mdp.solve()` from Python (the
arguments converted, the interpreter released, the arrays returned) against the median
solve time that `active-irl solve --time N --json` reports for the same file (the file
already read), both over N runs in one process each; the two alternate over several rounds,
and each figure is the median of its rounds' medians (the machine's speed drifts).

    python python/bench/call_overhead.py --cli target/release/active-irl
"""

import argparse
import json
import pathlib
import statistics
import subprocess
import tempfile
import time

import active_irl as ai

SIZES = [(1, 1), (2, 2), (8, 8), (32, 32), (128, 128)]


def python_median(mdp, runs):
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        mdp.solve()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def cli_median(binary, path, runs):
    out = subprocess.run([binary, "solve", str(path), "--time", str(runs), "--json"],
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)["solve_seconds"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cli", required=True, help="the active-irl binary")
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    print("| grid | states | CLI solve (ms) | Python solve (ms) | overhead (us) | ratio |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for width, height in SIZES:
            mdp = ai.Mdp.gridworld(width, height, reward="smooth", seed=1, gamma=0.95)
            path = pathlib.Path(folder) / f"grid{width}.mdp.json"
            mdp.save(path)
            clis, pys = [], []
            for _ in range(args.rounds):
                clis.append(cli_median(args.cli, path, args.runs))
                pys.append(python_median(mdp, args.runs))
            cli, py = statistics.median(clis), statistics.median(pys)
            print(f"| {width}x{height} | {width * height} | {cli * 1e3:.4f} | {py * 1e3:.4f} "
                  f"| {(py - cli) * 1e6:.1f} | {py / cli:.2f} |")


if __name__ == "__main__":
    main()
