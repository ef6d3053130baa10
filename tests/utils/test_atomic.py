"""Atomic writes keep the umask's file mode (mkstemp alone would leave 0600)."""
import os
import stat

import pytest

from diffusivegrain.utils.atomic import atomic_path, write_json_atomic


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o002, 0o664), (0o077, 0o600)])
def test_written_file_respects_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        write_json_atomic(tmp_path / "metrics.json", {"a": 1})
        with atomic_path(tmp_path / "model.pt") as tmp:
            tmp.write_bytes(b"x")
    finally:
        os.umask(old)
    for name in ("metrics.json", "model.pt"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == mode, name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json", "model.pt"]


def test_failed_write_leaves_target_and_no_temp(tmp_path):
    target = tmp_path / "report.json"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["report.json"]


def test_staged_outputs_land_together_or_not_at_all(tmp_path):
    from diffusivegrain.utils.atomic import staged_outputs

    a, b = tmp_path / "a.json", tmp_path / "fig.png"
    with staged_outputs() as stage:
        stage(a).write_text("1")
        tmp_b = stage(b)
        assert tmp_b.suffix == ".png" and tmp_b.parent == tmp_path  # writers that go by the suffix still work
        tmp_b.write_text("png 1")
    assert a.read_text() == "1" and b.read_text() == "png 1"
    with pytest.raises(RuntimeError):
        with staged_outputs() as stage:
            stage(a).write_text("2")
            raise RuntimeError("the figure failed")
    assert a.read_text() == "1" and b.read_text() == "png 1"  # the previous set, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "fig.png"]
