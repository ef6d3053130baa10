import pytest

from diffusivegrain.worldmodels import NoChange, SystemState, WorldModelFileError, get, load_world_model, names

from .conftest import make_spec


def test_registry_refuses_an_unknown_name_listing_the_known_ones():
    with pytest.raises(KeyError) as e:
        get("diffusive_grain")
    msg = str(e.value)
    assert "unknown world model 'diffusive_grain'" in msg
    for n in names():
        assert n in msg
    assert get("no_change") is NoChange


def test_no_change_round_trip(tmp_path):
    s = SystemState(robot=[1.0, 2.0, 0.5], obstacles=[[10.0, 20.0]])
    path = NoChange(make_spec()).save(tmp_path / "nc.pt")
    m = load_world_model(path)
    out = m.step([s], ["AF"])[0]
    assert out is not s and (out.obstacles == s.obstacles).all() and (out.robot == s.robot).all()


def test_a_file_that_is_no_world_model_is_refused(tmp_path):
    import torch

    torch.save({"kind": "env"}, tmp_path / "x.pt")
    with pytest.raises(WorldModelFileError, match="x.pt: field 'format'"):
        load_world_model(tmp_path / "x.pt")
    with pytest.raises(WorldModelFileError, match="not found"):
        load_world_model(tmp_path / "missing.pt")


def test_the_simulator_upper_bound_registers_on_first_use():
    cls = get("simulator")
    assert cls.name == "simulator" and not cls.uses_images
