import json
import math

import numpy as np
import pytest

from vlmnav_app.core.replay_log import ReplayImageWriter
from vlmnav_app.errors import UserError
from vlmnav_app.jsonsafe import json_safe
from vlmnav_app.runner.records import EpisodeWriter, read_steps
from vlmnav_app.vlm.images import decode_jpeg


def test_lines_are_on_disk_as_soon_as_written(tmp_path):
    writer = EpisodeWriter(tmp_path / "run")
    writer.write_line({"type": "step", "step": 0, "d": math.inf, "v": np.float32(1.5)})
    # Read while the writer is still open: the line is complete and strict JSON.
    lines = (tmp_path / "run" / "steps.jsonl").read_text().splitlines()
    assert json.loads(lines[0]) == {"type": "step", "step": 0, "d": None, "v": 1.5}
    writer.close()


def test_images_are_written_whole(tmp_path):
    rgb = np.zeros((48, 64, 3), np.uint8)
    rgb[..., 0] = 255
    names = ReplayImageWriter(tmp_path).write("s0007", {"annotated": rgb, "map": None})
    assert names == {"annotated": "images/s0007_annotated.jpg"}  # None: nothing written
    decoded = decode_jpeg((tmp_path / names["annotated"]).read_bytes())
    assert decoded.shape == (48, 64, 3) and decoded[..., 0].mean() > 240
    assert not list(tmp_path.glob("images/*.part"))


def test_a_previous_run_is_never_overwritten(tmp_path):
    with EpisodeWriter(tmp_path) as writer:
        writer.write_line({"type": "step"})
    with pytest.raises(UserError, match="already exists"):
        EpisodeWriter(tmp_path)


def test_a_torn_last_line_is_skipped(tmp_path):
    path = tmp_path / "steps.jsonl"
    path.write_text('{"type": "step", "step": 0}\n{"type": "st')
    assert read_steps(path) == [{"type": "step", "step": 0}]


def test_json_safe_handles_numpy_and_non_finite():
    assert json_safe({"a": (1, np.int64(2)), "b": np.array([0.5, np.nan])}) == {"a": [1, 2], "b": [0.5, None]}


def test_json_safe_of_a_dataclass_is_json_safe_of_its_asdict():
    """Nested dataclasses, numpy values, tuples, non-finite floats and a class (kept as it is):
    one walk gives what asdict and then json_safe gave, key order included."""
    import json
    from dataclasses import asdict, dataclass, field

    @dataclass
    class Inner:
        pose: tuple = (1.0, np.float32(2.5), float("inf"))
        values: np.ndarray = field(default_factory=lambda: np.array([[1, 2], [3, 4]]))

    @dataclass
    class Outer:
        name: str = "x"
        inner: Inner = field(default_factory=Inner)
        inners: list = field(default_factory=lambda: [Inner(pose=(np.nan,)), {"k": Inner()}])
        by_number: dict = field(default_factory=lambda: {1: np.int64(7), "b": None})
        kind: type = Inner

    value = Outer()
    expected = json_safe(asdict(value))
    assert json_safe(value) == expected
    assert list(json_safe(value)) == list(expected) == ["name", "inner", "inners", "by_number", "kind"]
    assert json.dumps({k: v for k, v in json_safe(value).items() if k != "kind"}, allow_nan=False)
    assert json_safe(value)["inner"] == {"pose": [1.0, 2.5, None], "values": [[1, 2], [3, 4]]}
    assert json_safe(value)["kind"] is Inner
