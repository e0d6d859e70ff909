"""`params.write_copy`: a parameter set with some values replaced, as a user file that loads like the original."""
import pytest

from lsffc_cosim.errors import InputError
from lsffc_cosim.plant.params import load_params, write_copy


def test_copy_replaces_only_the_given_values(tmp_path):
    path = write_copy("lab25kn", tmp_path, {"valve_hysteresis": 0.0, "F_c": 0.0}, "lab25kn-test", "test: off")
    assert path == tmp_path / "lab25kn-test.json"
    orig, copy = load_params("lab25kn"), load_params(path)
    assert copy["valve_hysteresis"] == 0.0 and copy["F_c"] == 0.0 and orig["valve_hysteresis"] > 0
    assert {k: v for k, v in copy.items() if k not in ("valve_hysteresis", "F_c")} == \
        {k: v for k, v in orig.items() if k not in ("valve_hysteresis", "F_c")}
    assert copy.name == "lab25kn-test" and copy.sources["F_c"] == "test: off"


def test_copy_refuses_a_parameter_the_set_lacks(tmp_path):
    with pytest.raises(InputError, match="no_such"):
        write_copy("lab25kn", tmp_path, {"no_such": 1.0}, "x", "why")
    assert not any(tmp_path.iterdir())
