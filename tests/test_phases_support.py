"""SupportPhase: construction, helpers and strict JSON parsing."""

import math

import pytest
import torch

from deepgait_warp.errors import UserInputError
from deepgait_warp.frames import matrix_to_rpy, rpy_to_matrix
from deepgait_warp.phases import SupportPhase, parse_phase_dict

FEET = [[0.34, 0.2, 0.0], [0.34, -0.2, 0.0], [-0.34, 0.2, 0.0], [-0.34, -0.2, 0.0]]


def phase_json(**over):
    d = {"base_position": [0, 0, 0.5], "base_rpy": [0.1, -0.2, 0.3], "base_velocity": [0.1, 0, 0],
         "feet": FEET, "contacts": [1, 1, 1, 0], "t_elapsed": 0.3, "t_switch": 0.6}
    d.update(over)
    return d


def test_rpy_round_trip_and_rotation():
    rpy = torch.tensor([[0.1, -0.2, 0.3], [0.0, 0.0, -3.0]], dtype=torch.float64)
    R = rpy_to_matrix(rpy)
    assert torch.allclose(R @ R.transpose(1, 2), torch.eye(3, dtype=torch.float64).expand(2, 3, 3), atol=1e-12)
    assert torch.allclose(matrix_to_rpy(R), rpy, atol=1e-12)


def test_json_round_trip_and_helpers():
    ph = SupportPhase.from_json([phase_json(), phase_json(contacts=[1, 1, 1, 1])])
    assert len(ph) == 2 and ph.contacts.dtype == torch.bool
    assert ph.num_contacts().tolist() == [3, 4]
    assert math.isclose(float(ph.yaw()[0]), 0.3, abs_tol=1e-12)
    back = SupportPhase.from_json(ph.to_json())
    assert torch.allclose(back.base_rotation, ph.base_rotation, atol=1e-12)
    both = SupportPhase.cat([ph, ph.clone()])
    assert len(both) == 4
    sel = both.select(torch.tensor([False, True, False, True]))
    assert len(sel) == 2 and sel.num_contacts().tolist() == [4, 4]
    assert len(both.index(0)) == 1
    f32 = ph.to("cpu", torch.float32)
    assert f32.feet.dtype == torch.float32 and f32.contacts.dtype == torch.bool


@pytest.mark.parametrize("field,value,needle", [
    ("base_position", [0, 0], "base_position"),
    ("base_rpy", [0, 0, float("nan")], "base_rpy[2]"),
    ("feet", FEET[:3], "feet"),
    ("feet", [[0, 0], *FEET[1:]], "feet[0]"),
    ("contacts", [1, 1, 2, 0], "contacts[2]"),
    ("contacts", [1, 1, 1], "contacts"),
    ("t_elapsed", -0.1, "t_elapsed"),
    ("t_switch", "1", "t_switch"),
])
def test_bad_fields_are_named(field, value, needle):
    with pytest.raises(UserInputError, match=r"phase\." + needle.replace("[", r"\[").replace("]", r"\]")):
        parse_phase_dict(phase_json(**{field: value}), "phase")


def test_missing_and_extra_fields():
    d = phase_json()
    del d["t_switch"]
    with pytest.raises(UserInputError, match="t_switch: missing"):
        parse_phase_dict(d)
    with pytest.raises(UserInputError, match="omega: unknown"):
        parse_phase_dict(phase_json(omega=[0, 0, 0]))
