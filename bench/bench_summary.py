#!/usr/bin/env python3
"""Summary of Google Benchmark JSON files (bench/run_benchmarks.sh) as a Markdown table.

    python3 bench/bench_summary.py bench/results/*.json

One row per benchmark (the median when the run had --benchmark_repetitions): time per call (wall
time for the runner's kernels, which use threads; CPU time for the single-threaded ones), its
rate (GFLOP/s, GB/s, or M items/s for DTW cells), and the rate against the ceiling measured in
the same run: GFLOP/s against one thread of BM_gemm/cblas_sgemm 2048³ times the benchmark's threads,
GB/s against BM_memcpy_ceiling (copying the same bytes once).
"""
import json
import re
import sys

SGEMM_CEILING = "BM_gemm/cblas_sgemm/M:2048/N:2048/K:2048"
MEMCPY_CEILING = "BM_memcpy_ceiling"


def short(name):
    return re.sub(r"/(min_warmup_time:[0-9.]+|real_time)", "", name)


def rows(files):
    """name → the benchmark entry (median aggregate if present, else the single iteration run)."""
    out, context = {}, {}
    for path in files:
        with open(path) as f:
            data = json.load(f)
        context.setdefault(path, data.get("context", {}))
        for b in data["benchmarks"]:
            name = short(b.get("run_name", b["name"]))
            if b.get("run_type") == "aggregate":
                if b.get("aggregate_name") == "median":
                    out[name] = b
            elif name not in out or out[name].get("run_type") != "aggregate":
                out[name] = b
    return out, context


def main(files):
    if not files:
        sys.exit("usage: bench_summary.py RESULT.json...")
    bench, context = rows(files)
    gflops_ceiling = bench.get(SGEMM_CEILING, {}).get("GFLOP/s")
    bytes_ceiling = bench.get(MEMCPY_CEILING, {}).get("bytes_per_second")
    for path, c in context.items():
        print(f"{path}: {c.get('date', '?')}, load average {c.get('load_avg', '?')}, "
              f"OPENBLAS_CORETYPE {c.get('OPENBLAS_CORETYPE', '?')}")
    print()
    print("| benchmark | time | rate | vs ceiling |")
    print("|---|---|---|---|")
    for name, b in bench.items():
        unit = b.get("time_unit", "us").replace("us", "µs")
        # the clock the benchmark is measured by (the rates use the same one)
        t = b["real_time"] if "/real_time" in b.get("run_name", b["name"]) else b["cpu_time"]
        time = f"{t:.0f} {unit}" if t >= 100 else f"{t:.1f} {unit}"
        ratio = "—"
        if "GFLOP/s" in b:
            rate = f"{b['GFLOP/s']:.1f} GFLOP/s"
            if gflops_ceiling and name != SGEMM_CEILING:
                ratio = f"{b['GFLOP/s'] / (gflops_ceiling * b.get('threads', 1)):.2f}"
        elif "bytes_per_second" in b:
            rate = f"{b['bytes_per_second'] / 1e9:.2f} GB/s"
            if bytes_ceiling and name != MEMCPY_CEILING:
                ratio = f"{b['bytes_per_second'] / bytes_ceiling:.2f}"
        elif "items_per_second" in b:
            rate = f"{b['items_per_second'] / 1e6:.0f} M cells/s"
        else:
            rate = "—"
        if name in (SGEMM_CEILING, MEMCPY_CEILING):
            ratio = "ceiling"
        print(f"| {name} | {time} | {rate} | {ratio} |")


if __name__ == "__main__":
    main(sys.argv[1:])
