"""Campaign throughput (issue 14): the vectorized core against the scalar batch, 1 vs 2 Dask workers.

All figures are measured in this one run, on this machine:

* scalar: ``sub_autopilot.sil.batch.run`` of ``step`` for ``--duration-s`` at 20 kt (after one
  warm-up run): its real-time factor (simulated s / wall s of the whole call);
* vectorized in-process: ``run_fleet`` of ``--chunk`` perturbed vehicles (aggregate simulated s
  per wall s, set-up included);
* campaign: ``run_campaign`` of ``--vehicles`` vehicles on a LocalCluster of 1 and of 2 workers,
  wall time from the call to the Parquet and report written (trims, designs, cluster start
  included), and the same with the compensator cache cold (empty directory) and warm.

Ratios are printed against the scalar real-time factor of the same run.  ``--json`` for JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicles", type=int, default=2000)
    ap.add_argument("--duration-s", type=float, default=300.0)
    ap.add_argument("--chunk", type=int, default=1000)
    ap.add_argument("--workers", default="1,2", help="LocalCluster sizes to measure")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    os.environ["SUB_AUTOPILOT_CACHE_DIR"] = str(tmp / "cache")
    import dataclasses

    from sub_autopilot.mbc import DiscreteMBC
    from sub_autopilot.schedule import load_schedule
    from sub_autopilot.sil import batch
    from sub_autopilot.sil.campaign import CampaignSpec, _vehicle, run_campaign, run_inputs
    from sub_autopilot.sil.fleet import run_fleet
    from sub_autopilot.sil.scenarios import load_scenario
    from sub_sim.vehicle import load_vehicle

    out = {"vehicles": a.vehicles, "duration_s": a.duration_s, "chunk": a.chunk}
    sch = load_schedule("plant")
    t0 = time.perf_counter()
    DiscreteMBC(sch, 0.1)
    out["compensator_cold_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    DiscreteMBC(sch, 0.1)
    out["compensator_warm_s"] = time.perf_counter() - t0
    sc = dataclasses.replace(load_scenario("step"), duration_s=a.duration_s)
    batch.run(sc)
    t0 = time.perf_counter()
    batch.run(sc)
    w = time.perf_counter() - t0
    out["scalar_x_real_time"] = a.duration_s / w
    print(f"scalar batch: {out['scalar_x_real_time']:.0f}x real time", file=sys.stderr)
    spec = CampaignSpec(scenario="step", vehicles=a.chunk, speeds_kt=[20.0], duration_s=a.duration_s)
    base = load_vehicle()
    t0 = time.perf_counter()
    vs = [_vehicle(base, run_inputs(spec, i)) for i in range(a.chunk)]
    run_fleet(sc, vs)
    w = time.perf_counter() - t0
    out["fleet_in_process_x_real_time"] = a.chunk * a.duration_s / w
    out["fleet_in_process_ratio"] = out["fleet_in_process_x_real_time"] / out["scalar_x_real_time"]
    print(f"vectorized, {a.chunk} vehicles, one process: {out['fleet_in_process_ratio']:.1f}x scalar", file=sys.stderr)
    for nw in [int(x) for x in a.workers.split(",")]:
        spec = CampaignSpec(
            scenario="step", vehicles=a.vehicles, speeds_kt=[20.0], duration_s=a.duration_s, chunk=a.chunk
        )
        s = run_campaign(spec, tmp / f"w{nw}", workers=nw, progress=False)
        out[f"campaign_{nw}w_wall_s"] = s["wall_s"]
        out[f"campaign_{nw}w_x_real_time"] = s["aggregate_x_real_time"]
        out[f"campaign_{nw}w_ratio"] = s["aggregate_x_real_time"] / out["scalar_x_real_time"]
        print(f"campaign {a.vehicles} x {a.duration_s:g} s, {nw} worker(s): {s['wall_s']:.1f} s, "
              f"{out[f'campaign_{nw}w_ratio']:.1f}x scalar", file=sys.stderr)  # fmt: skip
    if a.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:34s} {v:.4g}" if isinstance(v, float) else f"{k:34s} {v}")


if __name__ == "__main__":
    main()
