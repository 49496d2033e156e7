"""Every registered entity's FMUs (FMI 2.0 and 3.0) pass FMPy's validation and simulate with FMPy."""

from __future__ import annotations

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cosot.fmus import entities
from cosot.fmus.build import build

NAMES = sorted(entities.ENTITIES)


@pytest.mark.parametrize("name", NAMES)
def test_validates_and_simulates(name):
    result = build(entities.spec(name))
    for fmu in (result.fmi2, result.fmi3):
        assert validate_fmu(str(fmu)) == [], fmu
        md = fmpy.read_model_description(str(fmu))
        step = float(md.defaultExperiment.stepSize)
        res = fmpy.simulate_fmu(str(fmu), stop_time=20 * step, step_size=step, output_interval=step)
        assert len(res) == 21
        assert all(np.isfinite(res[n]).all() for n in res.dtype.names), fmu
