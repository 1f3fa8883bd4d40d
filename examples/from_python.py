"""From Python: scan the simulated rig, take the flux with its uncertainty, fit a model, draw a diagram.

Run: python examples/from_python.py [OUT_DIR]     (writes OUT_DIR/runs.sqlite and OUT_DIR/polar.png)

It prints one line per result and, last, a JSON object of the figures (the test reads it).
"""

import json
import sys
from pathlib import Path

import goniorig


def main(out_dir: str = "goniorig-example") -> dict[str, object]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    # a 1000 lm Warn spot (cos⁸) on the simulated rig, on a 30° × 10° grid
    run = goniorig.scan(sim=True, grid="30x10", luminaire="spot:flux=1000,s=8", seed=1, db=out / "runs.sqlite")
    result = run.result()  # what `rig scan --json` prints
    flux = run.flux()
    print(f"run {run.run_id}: {flux.flux_lm:.1f} ± {flux.flux_u_lm:.1f} lm ({flux.method} quadrature)")
    print(f"simulated truth {result['sim_truth_flux_lm']:.1f} lm")

    fit = run.fit()  # the preferred model of the search, with credible intervals
    phi = fit.result.params["flux_lm"]
    print(f"fit: {fit.chosen}, flux {phi['median']:.1f} lm (95 % {phi['lo95']:.1f} – {phi['hi95']:.1f})")

    polar = run.plot("polar", out / "polar.png")
    print(f"wrote {polar}")
    return {
        "run_id": run.run_id,
        "flux_lm": flux.flux_lm,
        "flux_u_lm": flux.flux_u_lm,
        "truth_lm": result["sim_truth_flux_lm"],
        "fit_model": fit.chosen,
        "fit_flux": phi,
        "plot": str(polar),
    }


if __name__ == "__main__":
    print(json.dumps(main(*sys.argv[1:2])))
