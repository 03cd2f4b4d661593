"""Regenerate the sample run directories in ``data_samples/`` (fixed seeds: reproducible).

Usage::

    python data_samples/make_samples.py            # both cases, refuses to overwrite
    python data_samples/make_samples.py --overwrite
    python data_samples/make_samples.py --case choi1994-case2 --overwrite

Each case is the paper's experiment, simulated: a stepped run-up then coast-down over
2-20 Hz in 0.5 Hz steps (2 s records at 4.8 kHz, lengthened below 4.5 Hz to hold 9
revolutions; 1 s settling per step; one continuous history), with backward whirl triggered
where Choi (1994) saw it (case 1: tapped at the first step >= 4.1 Hz, and the coast-down
starts from backward rolling at 20 Hz; case 2: tapped at 7 Hz), plus stator-free baselines
around the rotor's natural frequency.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rubexp.rig import load_rig
from rubexp.sim.sensors import SensorSettings
from rubexp.sim.sweeps import paper_triggers, simulate_run, speed_range

HERE = Path(__file__).resolve().parent
#: One seed per case, fixed so the committed samples can be regenerated sample for sample.
SEEDS = {"choi1994-case1": 1994, "choi1994-case2": 1995}
#: The unbalance sits 0.7 rad ahead of the (arbitrary) gear reference.
ECCENTRICITY_PHASE_RAD = 0.7
#: The default chain, with a gear cut a little less precisely (1 mrad rms tooth-spacing
#: errors, ~1 % of the pitch): a clearer tooth signature to align 1X phase across records;
#: and the proximeters at 1 V/mm (a +-10 mm range) so that case 2's large forward-whirl
#: runouts near 14 Hz do not clip the ADC.
SENSORS = SensorSettings(gear_tooth_error_rms_rad=1e-3, prox_sensitivity_v_per_mm=1.0)
COMMON = dict(sensor_settings=SENSORS, duration_s=2.0, min_revolutions=9.0, settle_s=1.0,
              sample_rate_hz=4800.0, noise=1.0,
              baseline=True, baseline_settle_s=3.0, format="h5", sweep="both",
              eccentricity_phase_rad=ECCENTRICITY_PHASE_RAD)


def make(case: str, out_root: Path, overwrite: bool) -> Path:
    """Write ``out_root/<case>`` for one bundled case."""
    rig = load_rig(case)

    def progress(done: int, total: int, name: str) -> None:
        print(f"{case}: [{done}/{total}] {name}", file=sys.stderr)

    return simulate_run(rig, out_root / case, speeds_hz=speed_range(2.0, 20.0, 0.5),
                        seed=SEEDS[case], overwrite=overwrite, progress=progress,
                        **paper_triggers(rig), **COMMON)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=sorted(SEEDS), action="append",
                    help="case to make (default: both)")
    ap.add_argument("--out", type=Path, default=HERE, help="folder of the run directories")
    ap.add_argument("--overwrite", action="store_true", help="replace existing samples")
    args = ap.parse_args(argv)
    for case in args.case or sorted(SEEDS):
        print(make(case, args.out, args.overwrite))
    return 0


if __name__ == "__main__":
    sys.exit(main())
