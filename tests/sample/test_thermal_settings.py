"""dem.sample.temperature_K (issue 31): 0, the default, is today's static relaxation; a temperature above 0
is refused, before any job and at the sample back end's seam, in one line saying what is missing."""

import numpy as np
import pytest

from msdem.config import schema_default
from msdem.config_check import check_config
from msdem.errors import InputError
from msdem.sample.factory import make_backend
from msdem.sample.state import SampleSettings
from msdem.tersoff import PAPER_TABLE2


def test_temperature_defaults_to_the_static_relaxation():
    assert schema_default("dem.sample.temperature_K") == 0.0
    assert SampleSettings.from_config().temperature_K == 0.0
    batch = make_backend(PAPER_TABLE2, np.eye(3)[None], SampleSettings.from_config(), device="cpu", a_A=5.431,
                         seed=0)
    assert batch.n_atoms == 8


def test_a_thermal_dem_sample_is_refused_with_what_is_missing():
    settings = SampleSettings.from_config({"temperature_K": 300.0})
    with pytest.raises(InputError, match=r"^dem\.sample\.temperature_K = 300: .*missing their SampleBackend") as exc:
        make_backend(PAPER_TABLE2, np.eye(3)[None], settings, device="cpu", a_A=5.431, seed=0)
    assert "\n" not in str(exc.value) and "use 0 (static relaxation)" in str(exc.value)
    with pytest.raises(InputError, match=r"^c\.yaml: dem\.sample\.temperature_K = 300: "):
        check_config({"dem": {"sample": {"temperature_K": 300}}}, "c.yaml")
    check_config({"dem": {"sample": {"temperature_K": 0}}}, "c.yaml")  # 0 passes
    with pytest.raises(InputError, match="temperature_K"):
        SampleSettings.from_config({"temperature_K": -1.0})
