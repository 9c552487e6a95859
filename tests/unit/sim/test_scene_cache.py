"""The compiled-scene cache (sim_bridge.scene): one entry per checkout, since the MJCF names the
meshes by absolute path. Two clones on one machine shared an entry, and deleting the clone that
built it broke the other (MuJoCo: "Error opening file .../base.stl")."""

import shutil

from sim_bridge import scene
from sim_bridge.config import urdf_path


def test_a_deleted_checkout_does_not_take_another_checkouts_scene_with_it(tmp_path, monkeypatch):
    monkeypatch.setenv("CAUSEWAY_CACHE", str(tmp_path / "cache"))
    here = urdf_path()
    other = tmp_path / "other_clone" / "urdf"
    shutil.copytree(here.parent, other)  # the same files in another checkout

    monkeypatch.setattr(scene, "urdf_path", lambda: other / here.name)
    other_xml = scene.scene_xml_path()
    assert str(other.resolve()) in other_xml.read_text()  # its meshes, by absolute path

    monkeypatch.setattr(scene, "urdf_path", urdf_path)
    own_xml = scene.scene_xml_path()
    assert own_xml != other_xml
    assert str(other.resolve()) not in own_xml.read_text()

    shutil.rmtree(other.parent)  # the other clone is deleted
    model = scene.build_model()  # this checkout's scene still loads
    assert model.nmesh > 0
