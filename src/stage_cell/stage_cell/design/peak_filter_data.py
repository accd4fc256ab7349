"""The data of the peak filter design (003 Sec. 4.1 "pre-experiment"): the only code that sees the model.

``python -m stage_cell.design.peak_filter_data [GENERATE_YAML]`` reads
``config/designs/data/peak_filter_scan_x/generate.yaml`` (default) and writes, next to it:

* ``frd.npz`` -- ``P(j w_k)`` of the 6-DOF truth model (ZOH at T_u, i.e. what a digital controller
  measures from its output to its sensor, 003 eq. (2), Fig. 2) and the fixed diagonal controller
  ``C(j w_k)`` (003 eq. (3), Fig. 8) on 1000 log-spaced points from 1 to 500 Hz (003 Sec. 4.2);
* ``scan_error.npz`` -- the x-axis scanning error (reference minus measured position) in four
  scan regions of the scan scenario simulated by the offline engine without a peak filter.

The design (:mod:`stage_cell.design.peak_filter`) reads only these files.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from stage_cell.config import CONFIG_DIR, load_yaml
from stage_cell.core import feedback as fb
from stage_cell.core.discretize import zoh

DEFAULT_SOURCE = CONFIG_DIR / "designs" / "data" / "peak_filter_scan_x" / "generate.yaml"


def scan_regions(error: np.ndarray, period_s: float, count: int, start_s: float, length_s: float) -> np.ndarray:
    """``count`` consecutive regions of ``length_s`` from ``start_s`` as rows (003 Sec. 4.2)."""
    start, length = round(start_s / period_s), round(length_s / period_s)
    if start + count * length > len(error):
        raise ValueError(f"the run has {len(error)} samples; the regions need {start + count * length}")
    return np.asarray(error[start:start + count * length]).reshape(count, length)


def generate(source: Path = DEFAULT_SOURCE) -> dict[str, Path]:
    from stage_cell.engine.offline import run_offline
    from stage_cell.scenario import build_servo, load_plant, load_scenario

    spec = load_yaml(source)
    spec.raw("description", "")
    plant = load_plant(spec.string("plant"))
    folder = source.parent
    scenario = load_scenario(str(folder / spec.string("scan_scenario")))
    grid = spec.section("frequency_grid")
    f = np.logspace(np.log10(grid.number("start_hz", positive=True)), np.log10(grid.number("stop_hz", positive=True)),
                    grid.integer("points", minimum=2))
    grid.done()
    T_u, T_y = scenario.periods.T_u, scenario.periods.T_y
    if scenario.periods.n_y != 1:
        raise ValueError("the FRF data are taken at T_u; the scan scenario must have T_y = T_u")
    system = plant.truth.system
    P = zoh(system, T_u).frequency_response(f)
    axes, inputs = system.output_names, system.input_names
    x_axis = scenario.feedback.controller.output
    controllers = spec.section("controllers")
    C = np.zeros((len(f), len(axes)), dtype=complex)
    descriptions = []
    for i, axis in enumerate(axes):
        if axis == x_axis:
            loop = build_servo(scenario).loops[0]
            controller = loop.controller
            fbs = scenario.feedback
            descriptions.append(f"{axis}: {fbs.law} from {scenario.file}")
        else:
            c = controllers.section(axis)
            gains = fb.pid_pole_placement(c.number("mass_kg", positive=True), c.number("viscosity", 0.0, minimum=0.0),
                                          c.number("bandwidth_hz", positive=True))
            c.done()
            controller = fb.pid_controller(*gains, T_y)
            descriptions.append(f"{axis}: pid {dict(c.data)}")
        C[:, i] = controller.frequency_response(f)[:, 0, 0]
    controllers.done()
    regions_spec = spec.section("scan_regions")
    count, start_s, length_s = (regions_spec.integer("count", minimum=1), regions_spec.number("start_s", minimum=0.0),
                                regions_spec.number("length_s", positive=True))
    regions_spec.done()
    outputs = spec.section("outputs")
    frd_path, scan_path = folder / outputs.string("frd"), folder / outputs.string("scan")
    outputs.done()
    spec.done()
    run = run_offline(scenario)
    index = run.names["measured"].index(x_axis)
    error = run.signals["reference"][:, run.names["reference"].index(x_axis)] - run.signals["measured"][:, index]
    regions = scan_regions(error, T_u, count, start_s, length_s)
    np.savez_compressed(
        frd_path, frequencies_hz=f, P=P, C=C, outputs=np.array(axes), inputs=np.array(inputs),
        sample_time_s=np.array(T_u), controllers=np.array(descriptions),
        note=np.array("P: ZOH frequency response of the truth plant at T_u; C: discrete controllers at T_y = T_u"),
    )
    np.savez_compressed(
        scan_path, error_regions=regions, sample_time_s=np.array(T_u), axis=np.array(x_axis),
        region_start_s=np.array(start_s + length_s * np.arange(count)), region_length_s=np.array(length_s),
        note=np.array("reference minus measured position of the scan axis [m], one row per scan region"),
    )
    return {"frd": frd_path, "scan": scan_path}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", nargs="?", default=str(DEFAULT_SOURCE), help="generate.yaml of the design data")
    args = parser.parse_args(argv)
    for name, path in generate(Path(args.source)).items():
        print(f"{name}: {path} ({path.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
