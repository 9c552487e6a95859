"""Task library: shipped tasks, instruction matching, rejections."""

from __future__ import annotations

import pytest

from causeway_core.tasks import MAX_INSTRUCTION_CHARS, TaskLibrary, TaskSpec, load_task_library


@pytest.fixture(scope="module")
def lib():
    return load_task_library()


def test_shipped_library(lib):
    assert set(lib) == {"button", "plate", "shelf", "corn"}
    assert lib["button"] == TaskSpec("button", "press the button", "button", None, ("push the button",))
    assert (lib["plate"].manipulated_object, lib["plate"].destination) == ("bowl", "plate")
    assert (lib["shelf"].manipulated_object, lib["shelf"].destination) == ("bowl", "shelf")
    assert (lib["corn"].manipulated_object, lib["corn"].destination) == ("corn", "drawer")
    assert not lib["button"].has_grasp and lib["corn"].has_grasp
    assert lib.objects == {"button", "bowl", "plate", "shelf", "corn", "drawer"}


@pytest.mark.parametrize(
    "text, name",
    [
        ("put the corn in the drawer", "corn"),
        ("Put the corn in the drawer.", "corn"),
        ("  please   PUT the bowl on the shelf!! ", "shelf"),
        ("Please, press the button", "button"),
        ("push the button", "button"),
        ("put the bowl, on the plate", "plate"),
    ],
)
def test_match(lib, text, name):
    assert lib.match(text).name == name


@pytest.mark.parametrize("text", ["", "please", "put the bowl in the drawer", "press the buttons", "pleasepress the button"])
def test_unknown_is_none(lib, text):
    assert lib.match(text) is None


def test_over_long_and_non_string_rejected(lib):
    with pytest.raises(ValueError, match=str(MAX_INSTRUCTION_CHARS)):
        lib.match("press the button " + "x" * MAX_INSTRUCTION_CHARS)
    with pytest.raises(TypeError, match="string"):
        lib.match(None)


def test_library_rejects_bad_entries():
    with pytest.raises(ValueError, match="duplicate task name"):
        TaskLibrary([TaskSpec("a", "do a", "x"), TaskSpec("a", "do b", "y")])
    with pytest.raises(ValueError, match="collides"):
        TaskLibrary([TaskSpec("a", "do a", "x"), TaskSpec("b", "Do A!", "y")])
    with pytest.raises(ValueError, match=r"tasks\[0\]: unknown key"):
        TaskLibrary.from_mapping({"tasks": [{"name": "a", "instruction": "do a", "manipulated_object": "x", "goal": 1}]})
    with pytest.raises(ValueError, match=r"tasks\[0\]\.manipulated_object is missing"):
        TaskLibrary.from_mapping({"tasks": [{"name": "a", "instruction": "do a"}]})
    with pytest.raises(ValueError, match="destination equals"):
        TaskSpec("a", "do a", "x", "x")
