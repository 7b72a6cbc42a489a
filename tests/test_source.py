"""softsim.source: safe YAML with positions, and pydantic errors turned into located SoftsimErrors."""

from __future__ import annotations

import time

import pytest
from pydantic import Field

from softsim.errors import SoftsimError
from softsim.source import (
    StrictModel, format_field_path, load_document, load_model, parse_document, read_text, validate,
)


class Item(StrictModel):
    length_m: float = Field(gt=0)
    name: str = "x"


class Root(StrictModel):
    items: tuple[Item, ...]
    count: int = 1


def _error(text: str, model=Root) -> SoftsimError:
    with pytest.raises(SoftsimError) as caught:
        validate(model, parse_document(text, "in.yaml"))
    return caught.value


def test_plain_data_and_positions():
    document = parse_document("items:\n  - length_m: 0.5\n    name: a\ncount: 2\n", "in.yaml")
    assert document.data == {"items": [{"length_m": 0.5, "name": "a"}], "count": 2}
    assert type(document.data["items"][0]["length_m"]) is float
    assert type(document.data["count"]) is int
    location = document.locate(("items", 0, "name"))
    assert (location.line, location.col) == (3, 11)
    # an unknown path falls back to its nearest located parent
    assert document.locate(("items", 0, "missing")).line == 2


@pytest.mark.parametrize(
    "text",
    [
        "a: !!python/object/apply:os.system ['echo pwned']\n",
        "a: !!python/name:os.system\n",
        "a: [1, !custom 2]\n",
        "!!map {a: 1}\n",
        "a: !!str 1\n",
    ],
)
def test_tags_are_refused_before_construction(text, tmp_path):
    marker = tmp_path / "pwned"
    text = text.replace("echo pwned", f"touch {marker}")
    with pytest.raises(SoftsimError) as caught:
        parse_document(text, "in.yaml")
    assert "tags are not allowed" in caught.value.message
    assert caught.value.location.line == 1
    assert not marker.exists()


def test_malformed_and_duplicate_keys():
    with pytest.raises(SoftsimError) as caught:
        parse_document("a: [1, 2\nb: 3\n", "in.yaml")
    assert caught.value.location.line == 2 and "malformed YAML" in caught.value.message
    with pytest.raises(SoftsimError) as caught:
        parse_document("a: 1\na: 2\n", "in.yaml")
    assert "duplicate key" in caught.value.message and caught.value.location.line == 2


def test_unknown_field_located_at_its_key():
    error = _error("items:\n  - length_m: 1\n    lenght_m: 2\n")
    assert error.field_path == "items[0].lenght_m"
    assert error.message == "unknown field 'lenght_m'"
    assert (error.location.line, error.location.col) == (3, 5)


def test_constraint_type_and_missing_messages():
    error = _error("items:\n  - length_m: -1\n")
    assert error.field_path == "items[0].length_m" and error.message.startswith("must be > 0")
    assert error.location.line == 2
    error = _error("items:\n  - length_m: long\n")
    assert "must be a number" in error.message
    error = _error("items:\n  - name: a\n")
    assert error.field_path == "items[0].length_m" and error.message == "field required"
    assert error.location.line == 2
    error = _error("count: 1\n")
    assert error.field_path == "items" and error.message == "field required"


def test_nan_refused():
    assert "finite" in _error("items:\n  - length_m: .nan\n").message


def test_load_model_and_missing_file(tmp_path):
    path = tmp_path / "r.yaml"
    path.write_text("items: [{length_m: 2}]\n")
    assert load_model(Root, path).items[0].length_m == 2.0
    with pytest.raises(SoftsimError, match="does not exist"):
        load_document(tmp_path / "none.yaml")


def test_format_field_path():
    assert format_field_path(("gripper", "fingers", 1, "length_m")) == "gripper.fingers[1].length_m"
    assert format_field_path(()) == ""


class Numbers(StrictModel):
    length_m: float = 1.0
    count: int = 1
    xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    items: tuple[Item, ...] = ()
    label: int | None = None
    enabled: bool = False


@pytest.mark.parametrize(
    "text, field_path, message",
    [
        ("length_m: true\n", "length_m", "must be a number (got a boolean true)"),
        ("count: false\n", "count", "must be a whole number (got a boolean false)"),
        ("xyz_m: [0, true, 0]\n", "xyz_m[1]", "must be a number (got a boolean true)"),
        ("items: [{length_m: true}]\n", "items[0].length_m", "must be a number (got a boolean true)"),
        ("label: true\n", "label", "must be a whole number (got a boolean true)"),
    ],
)
def test_a_boolean_is_not_a_number(text, field_path, message):
    error = _error(text, Numbers)
    assert (error.field_path, error.message) == (field_path, message)
    assert error.location.line == 1


def test_ints_stay_good_floats_and_booleans_good_booleans():
    model = validate(Numbers, parse_document("length_m: 2\nxyz_m: [1, 2, 3]\nenabled: true\n", "in.yaml"))
    assert model.length_m == 2.0 and model.xyz_m == (1.0, 2.0, 3.0) and model.enabled is True


def test_a_misspelt_required_field_is_reported_as_unknown():
    error = _error("itemz: []\n")
    assert (error.field_path, error.message) == ("itemz", "unknown field 'itemz'")


def test_text_that_is_not_utf8_is_located_at_the_bad_byte(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("items:\n  - name: caf".encode() + b"\xe9\n")
    with pytest.raises(SoftsimError) as caught:
        load_document(path)
    assert str(caught.value).startswith(f"{path}:2:14: document: not UTF-8 text (byte 0xe9 at offset 20)")


def test_a_byte_order_mark_is_dropped(tmp_path):
    path = tmp_path / "bom.yaml"
    path.write_bytes(b"\xef\xbb\xbfcount: 2\n")
    assert read_text(path) == "count: 2\n"
    assert load_document(path).data == {"count": 2}


def test_an_alias_bomb_is_refused_at_its_alias():
    levels = ["a: &a [x, x, x, x, x, x, x, x, x, x]"]
    for level in range(1, 9):  # 10^9 values once expanded
        previous, name = chr(ord("a") + level - 1), chr(ord("a") + level)
        levels.append(f"{name}: &{name} [" + ", ".join([f"*{previous}"] * 10) + "]")
    started = time.perf_counter()
    with pytest.raises(SoftsimError) as caught:
        parse_document("\n".join(levels) + "\n", "bomb.yaml")
    assert time.perf_counter() - started < 2
    assert "more than 100000 values once its aliases are expanded" in caught.value.message
    assert caught.value.location.line == 5  # the first alias that passes the limit


def test_a_few_aliases_are_fine():
    document = parse_document("base: &base {length_m: 1}\nitems: [*base, *base]\n", "in.yaml")
    assert document.data["items"] == [{"length_m": 1}, {"length_m": 1}]
