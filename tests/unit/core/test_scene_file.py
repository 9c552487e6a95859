"""Scene files (causeway_core.scene): the committed one loads; each kind of bad input is refused
with the object and field named; a taught position replaces one object's and keeps the rest."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from causeway_core.paths import config_file
from causeway_core.scene import (SceneError, library_objects, load_overrides, load_scene, scene_bounds, taught,
                                 write_scene)

GOOD = {"frame_id": "link_base", "objects": {
    "bowl": {"position": [0.42, 0.10, 0.022], "orientation": [0.0, 0.0, 0.0, 1.0]},
    "plate": {"position": [0.27, 0.29, 0.012], "orientation": [0.0, 0.0, 0.7071068, 0.7071068]},
}}


def _write(tmp_path, data, name="scene.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_committed_scene_file_holds_every_object_of_the_task_library():
    scene = load_scene(config_file("scene.yaml"))
    assert set(scene.objects) == set(library_objects()) == {"button", "bowl", "plate", "shelf", "corn", "drawer"}
    for obj in scene.objects.values():
        assert abs(np.linalg.norm(obj.orientation) - 1.0) < 1e-12


def test_a_good_file_loads_in_link_base(tmp_path):
    scene = load_scene(_write(tmp_path, GOOD))
    assert scene.frame_id == "link_base"
    np.testing.assert_allclose(scene.objects["bowl"].position, [0.42, 0.10, 0.022])
    np.testing.assert_allclose(scene.positions()["plate"], [0.27, 0.29, 0.012])


def _bad(**change):
    data = yaml.safe_load(yaml.safe_dump(GOOD))
    for key, value in change.items():
        obj, _, field = key.partition("__")
        if field:
            if value is None:
                del data["objects"][obj][field]
            else:
                data["objects"][obj][field] = value
        else:
            data["objects"][obj] = value
    return data


@pytest.mark.parametrize("data, words", [
    (_bad(cup={"position": [0.3, 0.0, 0.02], "orientation": [0, 0, 0, 1]}), ["unknown object 'cup'", "bowl"]),
    (_bad(bowl__orientation=[0.0, 0.0, 0.0, 0.9]), ["bowl.orientation", "not a unit quaternion", "0.900000"]),
    (_bad(bowl__orientation=[1.0, 0.0, 0.0, 1.0]), ["bowl.orientation", "not a unit quaternion"]),
    (_bad(bowl__position=None), ["'bowl' misses position"]),
    (_bad(plate__orientation=None), ["'plate' misses orientation"]),
    (_bad(bowl__position=[0.42, 0.10]), ["bowl.position must be a list of 3 numbers"]),
    (_bad(bowl__position=[0.42, float("nan"), 0.02]), ["bowl.position has a non-finite entry"]),
    (_bad(bowl__position=[0.9, 0.1, 0.02]), ["bowl.position", "outside the workspace", "x = 0.9000"]),
    (_bad(bowl__position=[0.4, -0.7, 0.02]), ["outside the workspace", "y = -0.7000"]),
    (_bad(bowl__position=[0.4, 0.1, -0.05]), ["outside the workspace", "z = -0.0500"]),
    (_bad(bowl__position=[0.4, 0.1, 0.9]), ["outside the workspace", "z = 0.9000"]),
    (_bad(bowl__colour="red"), ["unknown fields ['colour']"]),
    ({"objects": GOOD["objects"]}, ["missing 'frame_id'"]),
    ({"frame_id": "front_camera", "objects": GOOD["objects"]}, ["frame_id 'front_camera'", "link_base"]),
    ({"frame_id": "link_base", "objects": {}}, ["no objects"]),
    ({"frame_id": "link_base"}, ["missing 'objects'"]),
])
def test_bad_input_is_a_clear_error(tmp_path, data, words):
    with pytest.raises(SceneError) as err:
        load_scene(_write(tmp_path, data))
    for w in words:
        assert w in str(err.value), (w, str(err.value))


def test_a_missing_file_and_a_required_object(tmp_path):
    with pytest.raises(SceneError, match="no scene file"):
        load_scene(tmp_path / "absent.yaml")
    with pytest.raises(SceneError, match=r"no pose for \['corn'\]"):
        load_scene(_write(tmp_path, GOOD), require=["bowl", "corn"])


def test_a_table_object_below_the_tcp_floor_is_accepted():
    """The plate's centre (z 12 mm) is below the TCP's floor (safety.yaml z >= 15 mm) but on the table."""
    (_, _, (z_lo, _)) = scene_bounds()
    assert z_lo < 0.012 < 0.015


def test_teaching_replaces_one_position_keeps_orientation_and_the_others(tmp_path):
    path = _write(tmp_path, GOOD)
    objects = taught(path, "plate", [0.30, 0.25, 0.015])
    write_scene(path, objects)
    again = load_scene(path)
    np.testing.assert_allclose(again.objects["plate"].position, [0.30, 0.25, 0.015])
    np.testing.assert_allclose(again.objects["plate"].orientation, [0, 0, 0.7071068, 0.7071068], atol=1e-6)
    np.testing.assert_allclose(again.objects["bowl"].position, [0.42, 0.10, 0.022])
    objects = taught(path, "shelf", [0.5, 0.3, 0.12])  # a new object: identity orientation
    np.testing.assert_allclose(objects["shelf"].orientation, [0, 0, 0, 1])
    with pytest.raises(SceneError, match="outside the workspace"):
        taught(path, "shelf", [0.5, 0.3, 0.8])
    with pytest.raises(SceneError, match="unknown object 'cup'"):
        taught(path, "cup", [0.5, 0.3, 0.1])
    fresh = taught(tmp_path / "new.yaml", "bowl", [0.4, 0.0, 0.03])  # no file yet: one object
    assert list(fresh) == ["bowl"]


def test_per_episode_overrides(tmp_path):
    path = _write(tmp_path, {"episodes": {0: {"bowl": GOOD["objects"]["bowl"]}, 3: {}}}, "over.yaml")
    over = load_overrides(path)
    assert set(over) == {0, 3} and list(over[0]) == ["bowl"] and over[3] == {}
    with pytest.raises(SceneError, match="episode keys are indices"):
        load_overrides(_write(tmp_path, {"episodes": {"first": {}}}, "b1.yaml"))
    with pytest.raises(SceneError, match="episode 2: unknown object 'cup'"):
        load_overrides(_write(tmp_path, {"episodes": {2: {"cup": GOOD["objects"]["bowl"]}}}, "b2.yaml"))


def test_an_object_given_twice_is_refused(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text("frame_id: link_base\nobjects:\n"
                    "  bowl: {position: [0.42, 0.10, 0.022], orientation: [0, 0, 0, 1]}\n"
                    "  bowl: {position: [0.30, 0.10, 0.022], orientation: [0, 0, 0, 1]}\n")
    with pytest.raises(SceneError, match="bowl given twice in one mapping"):
        load_scene(path)
