"""The model as the single source of truth: one value store, ``Model.variant`` validated as the file
is, one flattening step per model, and cache keys that cover every library a model uses."""
from __future__ import annotations

import sys
import textwrap

import numpy as np
import pytest

from hpsnet import ModelError
from hpsnet.core import cache
from hpsnet.assembly.flatten import flatten
from hpsnet.model.model import load
from hpsnet.assembly.system import mechanical

TWO = """
[parameters]
K_B = "95 N*m/rad"

[components.wheel]
type = "rotational.Inertia"
J = "0.03 kg*m^2"

[components.bar]
type = "rotational.Spring"
k = "K_B"

[components.pinion]
type = "rotational.Inertia"
J = 1e-4

[components.ground]
type = "rotational.Fixed"

[components.post]
type = "rotational.Spring"
k = "K_B"

[[connections]]
ports = ["wheel.flange", "bar.a"]
[[connections]]
ports = ["bar.b", "pinion.flange", "post.a"]
[[connections]]
ports = ["post.b", "ground.flange"]
"""


@pytest.fixture()
def two(tmp_path):
    p = tmp_path / "two.toml"
    p.write_text(textwrap.dedent(TWO))
    return load(p)


def test_each_value_is_stored_once(two):
    assert two.symbols["K_B"] == 95.0
    # the components read the model's store: no copy to keep in step
    assert two.components["bar"].values["k"] == 95.0
    assert two.params["bar"]["k"].symbol == "K_B"
    assert not hasattr(two.params["bar"]["k"], "value")
    two.symbols["K_B"] = 90.0
    assert two.components["bar"].values["k"] == 90.0 == two.components["post"].values["k"]


def test_variant_is_a_new_validated_model(two):
    v = two.variant(set={"K_B": "100 N*m/rad", "wheel.J": 0.04})
    assert v is not two and v.digest != two.digest
    assert v.symbols["K_B"] == 100.0 and v.symbols["wheel.J"] == 0.04
    assert two.symbols["K_B"] == 95.0                  # the base is unchanged
    assert v.components["bar"].values["k"] == 100.0
    # a variant's matrices follow its values
    K0 = mechanical(two).matrices()[2]
    K1 = mechanical(v).matrices()[2]
    assert K1[0, 0] == pytest.approx(100.0) and K0[0, 0] == pytest.approx(95.0)
    # same request, same digest (the cache key of its derivations)
    assert two.variant(set={"K_B": "100 N*m/rad", "wheel.J": 0.04}).digest == v.digest
    assert two.variant() is two


@pytest.mark.parametrize("key, value, needle", [
    ("K_B", "-5 N*m/rad", "set 'K_B'"),               # a named [parameters] value is bounds-checked too
    ("bar.k", -5, "must not be negative"),
    ("K_B", "5 kg", "dimension"),
    ("K_C", 1.0, "unknown parameter 'K_C'"),
    ("bar.kk", 1.0, "has no parameter 'kk'"),
    ("barr.k", 1.0, "unknown component 'barr'"),
    ("bar.k", True, "expected a quantity"),
])
def test_variant_rejects_what_the_file_would(two, key, value, needle):
    with pytest.raises(ModelError) as ei:
        two.variant(set={key: value}, origin="[scenarios.s]")
    msg = str(ei.value)
    assert needle in msg, msg
    assert "[scenarios.s]" in msg and two.file in msg, msg


def test_variant_replace_swaps_a_component(two):
    v = two.variant(replace={"post": {"type": "rotational.Spring", "k": "10 N*m/rad"}})
    assert v.symbols["post.k"] == 10.0
    with pytest.raises(ModelError, match="no component 'postt'"):
        two.variant(replace={"postt": {"type": "rotational.Spring", "k": 1.0}})
    with pytest.raises(ModelError, match="unknown component type"):
        two.variant(replace={"post": {"type": "rotational.Sprin", "k": 1.0}})


def test_flattening_runs_each_component_once_per_context(two, monkeypatch):
    calls = []
    cls = type(two.components["bar"])
    orig = cls.equations

    def counting(self, eq):
        calls.append(self.name)
        return orig(self, eq)

    monkeypatch.setattr(cls, "equations", counting)
    fl = flatten(two)
    assert flatten(two) is fl
    fl.context("time")
    fl.context("time")
    fl.context("linear")
    assert calls == ["bar", "post", "bar", "post"]
    from hpsnet.assembly.mechanics import assemble

    assemble(two)
    assemble(two)
    assert calls == ["bar", "post", "bar", "post"]     # the assembly reuses the flattened equations


def test_cache_key_covers_user_libraries(tmp_path, monkeypatch):
    """Editing a component of a ``[model] libraries`` package re-derives (it did not)."""
    lib = tmp_path / "userlib_kv"
    lib.mkdir()
    (lib / "__init__.py").write_text("")
    src = textwrap.dedent('''
        from hpsnet.model.component import Component, Param
        from hpsnet.core.ports import ROT

        class Stiff(Component):
            ports = {"a": ROT, "b": ROT}
            parameters = {"k": Param("N*m/rad", positive=True)}

            def equations(self, eq):
                d = eq.x("b") - eq.x("a")
                eq.flow("a", -SCALE * self.k * d)
                eq.flow("b", SCALE * self.k * d)
        SCALE = 1
    ''')
    (lib / "springs.py").write_text(src)
    monkeypatch.syspath_prepend(str(tmp_path))
    model_text = TWO.replace('type = "rotational.Spring"\nk = "K_B"\n\n[components.pinion]',
                             'type = "springs.Stiff"\nk = "K_B"\n\n[components.pinion]')
    model_text = "[model]\nlibraries = [\"userlib_kv\"]\n" + model_text
    p = tmp_path / "lib.toml"
    p.write_text(textwrap.dedent(model_text))
    k1 = mechanical(load(p)).matrices()[2][0, 0]
    (lib / "springs.py").write_text(src.replace("SCALE = 1", "SCALE = 2"))
    for name in list(sys.modules):
        if name.startswith("userlib_kv"):
            del sys.modules[name]
    from hpsnet.model import library

    library._module.cache_clear()
    cache.code_version.cache_clear()
    k2 = mechanical(load(p)).matrices()[2][0, 0]
    assert k1 == pytest.approx(95.0) and k2 == pytest.approx(190.0)


def test_warm_load_is_the_same_model(two):
    again = load(two.file)
    assert again.digest == two.digest
    assert again.symbols == two.symbols
    assert list(again.components) == list(two.components)
    M1, C1, K1 = mechanical(again).matrices()
    M0, C0, K0 = mechanical(two).matrices()
    assert np.array_equal(K1, K0) and np.array_equal(M1, M0)
