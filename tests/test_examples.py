"""The scenarios shipped in examples/ stay valid and do what their comment says."""
import math
from pathlib import Path

import numpy as np

from lsffc_cosim.cli.main import main
from lsffc_cosim.cosim.results import read_results_csv

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_pidf_example_tracks_its_sine(tmp_path):
    rc = main(["run", str(EXAMPLES / "pidf_sharghi2020.toml"), "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    res = read_results_csv(tmp_path / "results.csv")
    ref = 0.01 * np.sin(2 * math.pi * 2.0 * res.time)
    late = res.time >= 1.0  # after the start-up transient
    # a tuned PIDF around the actuator: tracking error a few percent of the 10 mm amplitude
    assert np.max(np.abs(res["plant.x"][late] - ref[late])) < 0.05 * 0.01
