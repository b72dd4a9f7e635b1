"""Baselines at their best: the sweeps that choose their settings per family.

For one bench preset, on held-out problems of their own (benchmark seed 1; the
benchmark proper uses seed 0), each setting below runs as a benchmark of its own
(`cprm.bench.runner.run_benchmark`, the same harness and timing), and its time to 90%
success is read off. The settings that reach 90% soonest go into the preset's
``[configs]`` by hand, citing this output (benchmarks/results/baselines-<preset>.txt).

1. Hybrid PRM: the Gaussian spread ``sigma``, then the bridge length ``bridge_sigma``
   at the best ``sigma`` (world units: the families live in the unit square and cube;
   the default is 0.1 of the space's extent, far wider than the passages).
2. The query connection of uniform PRM and Hybrid PRM: ``radius`` or ``global``.
3. Critical PRM's selection (``proportional``, the paper's draw from Γ·n candidates, or
   ``field``, with its stride in 3D) and λ, for the compact model.

Run: .venv/bin/python benchmarks/bench_baselines.py --preset narrow2d [--problems 30]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import tempfile
from pathlib import Path
from typing import Any

import harness  # noqa: F401  (one BLAS thread; import before numpy)
from cprm.bench.preset import load_bench_preset
from cprm.bench.runner import run_benchmark
from cprm.provenance import provenance
from harness import emit, loadavg, table

LEVEL = "0.9"


def time_to_90(preset: Any, method: str, config: dict[str, Any], problems: int, sweep: list[int] | None = None) -> dict:
    """One method with one config: its time to 90% success and its best success rate."""
    p = dataclasses.replace(preset, configs={**preset.configs, method: {**preset.configs.get(method, {}), **config}},
                            stop_at=0.95)
    if sweep:
        p = dataclasses.replace(p, sweeps={**p.sweeps, method: sweep})
    with tempfile.TemporaryDirectory() as out:
        result = run_benchmark(p, out, methods=[method], problems=problems, seed=1, progress=lambda _: None)
    best = max(pt["success_rate"] for pt in result.results["methods"][method])
    return {"config": config, "time_to_90_s": result.summary["time_to_success"][method][LEVEL], "best_success": best}


def cell(v: float | None) -> str:
    return "-" if v is None else f"{v:.4g}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="narrow2d")
    ap.add_argument("--problems", type=int, default=30)
    ap.add_argument("--out", default=None, help="JSON file for the rows (default: benchmarks/results/baselines-<preset>.json)")
    ap.add_argument("--parts", default="hybrid,query,critical", help="comma-separated: hybrid, query, critical")
    args = ap.parse_args()
    preset = load_bench_preset(args.preset)
    parts = set(args.parts.split(","))
    emit(f"cprm baseline sweeps, preset {preset.name}: {args.problems} held-out problems (benchmark seed 1); "
         f"load average {loadavg()}")
    out: dict[str, Any] = {"preset": preset.name, "problems": args.problems, "rows": {}}
    if "hybrid" in parts:
        rows = [time_to_90(preset, "hybrid", {"sigma": s, "bridge_sigma": s}, args.problems)
                for s in (0.005, 0.01, 0.02, 0.05, 0.1)]
        best = min((r for r in rows if r["time_to_90_s"]), key=lambda r: r["time_to_90_s"], default=rows[-1])
        sigma = best["config"]["sigma"]
        rows += [time_to_90(preset, "hybrid", {"sigma": sigma, "bridge_sigma": b}, args.problems)
                 for b in (0.005, 0.01, 0.02, 0.05, 0.1) if b != sigma]
        out["rows"]["hybrid"] = rows
        emit(table("1. Hybrid PRM: Gaussian spread sigma and bridge length (world units)",
                   ["sigma", "bridge_sigma", "time to 90% (s)", "best success"],
                   [[r["config"]["sigma"], r["config"]["bridge_sigma"], cell(r["time_to_90_s"]),
                     f"{r['best_success']:.0%}"] for r in rows]))
    if "query" in parts:
        rows = [dict(method=m, **time_to_90(preset, m, {"query_connection": q}, args.problems))
                for m in ("uniform", "hybrid") for q in ("radius", "global")]
        out["rows"]["query"] = rows
        emit(table("2. Query connection of uniform and Hybrid PRM", ["method", "query_connection", "time to 90% (s)",
                                                                     "best success"],
                   [[r["method"], r["config"]["query_connection"], cell(r["time_to_90_s"]), f"{r['best_success']:.0%}"]
                    for r in rows]))
    if "critical" in parts and "critical" in preset.models:
        sweep = [10, 15, 20, 30, 50, 100, 200, 500, 1000, 2000]
        dim = 3 if preset.family == "narrow3d" else 2
        settings: list[dict[str, Any]] = [{"selection": "proportional", "lam": lam} for lam in (2.0, 5.0, 10.0)]
        settings += [{"selection": "field", "lam": lam, "field": {"stride": s, "separation": 0.03 if dim == 2 else 0.05}}
                     for lam in (2.0, 3.0, 5.0) for s in ((1,) if dim == 2 else (1, 2))]
        rows = []
        for cfg in settings:
            feasible = [n for n in sweep if n > cfg["lam"] * math.log(n) + 1]
            rows.append(time_to_90(preset, "critical", cfg, args.problems, feasible))
        out["rows"]["critical"] = rows
        emit(table("3. Critical PRM (the compact model): selection, field stride and λ",
                   ["selection", "stride", "λ", "time to 90% (s)", "best success"],
                   [[r["config"]["selection"], r["config"].get("field", {}).get("stride", "-"), r["config"]["lam"],
                     cell(r["time_to_90_s"]), f"{r['best_success']:.0%}"] for r in rows]))
    out["provenance"] = provenance()
    path = Path(args.out or Path(__file__).parent / "results" / f"baselines-{preset.name}.json")
    path.write_text(json.dumps(out, indent=1) + "\n")
    emit(f"wrote {path}")


if __name__ == "__main__":
    main()
