"""A package's lazy names (shapeopt.lazy.lazy_names): loaded on first use, kept after."""

import json

import pytest

from shapeopt.lazy import lazy_names


def test_names_load_on_first_use_and_are_kept():
    calls = []
    package = {"__name__": "shapeopt"}
    getattr_, dir_ = lazy_names(package, {"dumps": "json", "ShapeOptError": ".errors"}, {"decoder": "json.decoder"},
                                {"answer": lambda: calls.append(1) or 42})
    assert getattr_("dumps") is json.dumps and package["dumps"] is json.dumps  # kept: next reads are plain
    from shapeopt.errors import ShapeOptError

    assert getattr_("ShapeOptError") is ShapeOptError  # relative to the package
    assert getattr_("decoder").__name__ == "json.decoder"
    assert getattr_("answer") == 42 and calls == [1]
    assert {"dumps", "ShapeOptError", "decoder", "answer", "__name__"} <= set(dir_())
    with pytest.raises(AttributeError, match="module 'shapeopt' has no attribute 'nothing'"):
        getattr_("nothing")
