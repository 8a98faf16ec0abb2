"""bemsweep.trajectory.toml_dumps writes TOML that reads back as what it was given: the
scene and config text in every output file, and the sweep folder's sweep.toml."""

import datetime
import math
import tomllib

from hypothesis import given
from hypothesis import strategies as st

from bemsweep.sweep import load_sweep
from bemsweep.trajectory import toml_dumps

keys = st.text(min_size=0, max_size=8)  # any text: quoted where not a bare key
scalars = (st.booleans() | st.integers(-(2**63), 2**63 - 1) | st.text(max_size=12)
           | st.floats(allow_nan=False))  # (nan != nan: checked apart)
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(keys, inner, max_size=3),
                      max_leaves=12)
documents = st.dictionaries(keys, values | st.dictionaries(keys, values, max_size=4), max_size=5)


@given(documents)
def test_toml_dumps_round_trips_nested_tables(doc):
    assert tomllib.loads(toml_dumps(doc)) == doc


def test_non_finite_floats_and_control_characters_round_trip():
    doc = {"t": {"a": math.inf, "b": -math.inf, "s": "tab\there \x7f \x00 \"q\" \\ é 😀", "d": {"x": [1, {"y": 2}]}}}
    back = tomllib.loads(toml_dumps(doc))
    assert back == doc
    assert math.isnan(tomllib.loads(toml_dumps({"t": {"n": math.nan}}))["t"]["n"])
    times = {"t": {"at": datetime.datetime(2026, 12, 15, 17, 30, 0, 5, tzinfo=datetime.timezone.utc),
                   "local": datetime.datetime(2026, 12, 15, 17, 30), "day": datetime.date(2026, 12, 15),
                   "clock": datetime.time(17, 30, 1)}}
    assert tomllib.loads(toml_dumps(times)) == times


def test_the_sweep_configs_round_trip():  # (the scene's: tests/test_scene.py)
    for name in ("quick", "paper", "quick-coupled"):
        config = load_sweep(f"configs/{name}.toml")
        assert tomllib.loads(toml_dumps(config.to_dict())) == config.to_dict()
