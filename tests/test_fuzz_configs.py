"""Hostile run parameters (issue 23's fuzz suite, its configuration part): whatever a yade-batch table or a
caller passes, validation ends in a config or a ParameterError naming the key - never another exception.

Property-based (hypothesis): each test draws a few hundred parameter dicts of declared keys (and some
unknown ones) with hostile values of every type."""

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from compaction import config as compaction_config
from disintegration import config as disintegration_config
from params import ParameterError
from testdata.fake_engine import fcc_packing, write_compaction_folder

HOSTILE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, -1, 0.0, 1e-300, 1e300, math.nan, math.inf, -math.inf, "", " ", "0", "1e3", "None"]),
    st.text(max_size=20),
    st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
    st.binary(max_size=8),
)

FUZZ = settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])


def raw_parameters(declared):
    keys = st.sampled_from(sorted(declared))
    unknown = st.text(min_size=1, max_size=8).filter(lambda k: k not in declared)
    return st.dictionaries(st.one_of(keys, keys, keys, unknown), HOSTILE, max_size=4)


def check(validate, raw):
    try:
        validate(raw)
    except ParameterError as exc:
        text = str(exc)
        assert "=" in text and "allowed" in text, text  # names key, value and what is allowed
    # any other exception fails the test: hypothesis shrinks it to the smallest hostile input


@FUZZ
@given(raw=raw_parameters(compaction_config.PARAMETERS.params))
def test_hostile_compaction_parameters_end_in_a_config_or_a_parameter_error(raw):
    check(compaction_config.validate, raw)


@pytest.fixture(scope="module")
def compact(tmp_path_factory):
    return write_compaction_folder(tmp_path_factory.mktemp("fuzz") / "compact", *fcc_packing())


def test_hostile_disintegration_parameters_end_in_a_config_or_a_parameter_error(compact):
    declared = {k: p for k, p in disintegration_config.PARAMETERS.params.items() if k != "state"}

    @FUZZ
    @given(raw=raw_parameters(declared))
    def fuzz(raw):
        check(disintegration_config.validate, {"state": str(compact), **raw})

    fuzz()


@FUZZ
@given(state=HOSTILE)
def test_a_hostile_state_path_is_a_parameter_error(state):
    check(disintegration_config.validate, {"state": state})


# --------------------------------------------------------------------------- parameter tables
def toml_literal():
    """A TOML value of any kind, as text."""
    scalar = st.one_of(
        st.integers(min_value=-(2**63), max_value=2**63 - 1).map(str),
        st.floats(allow_nan=True, allow_infinity=True).map(
            lambda x: "nan" if math.isnan(x) else ("inf" if x == math.inf else "-inf" if x == -math.inf else repr(x))
        ),
        st.booleans().map(lambda b: "true" if b else "false"),
        st.text(alphabet=st.characters(blacklist_categories=("Cs", "Cc")), max_size=10).map(
            lambda s: '"' + s.replace("\\\\", "\\\\\\\\").replace('"', '\\\\"') + '"'
        ),
    )
    return st.one_of(
        scalar,
        st.lists(scalar, max_size=3).map(lambda xs: "[" + ", ".join(xs) + "]"),
        scalar.map(lambda x: "{ value = " + x + " }"),
    )


TABLES = {
    "materials.toml": "load_materials",
    "dem.toml": "load_dem",
    "liquid.toml": "load_liquid",
    "formulations.toml": "load_formulations",
}


@FUZZ
@given(
    table=st.sampled_from(sorted(TABLES)),
    where=st.integers(min_value=0, max_value=10**6),
    field=st.sampled_from(["value", "unit", "source", "sd"]),
    literal=toml_literal(),
)
def test_a_hostile_value_in_a_parameter_table_is_a_parameter_error_naming_the_file(
    tmp_path_factory, table, where, field, literal
):
    import re

    import params

    text = (params.HERE / table).read_text()
    spots = [m for m in re.finditer(rf"\b{field} = ", text)]
    if not spots:
        return
    m = spots[where % len(spots)]
    end = text.index(",", m.end()) if field != "source" else text.index('"', text.index('"', m.end()) + 1) + 1
    hostile = text[: m.end()] + literal + text[end:]
    path = tmp_path_factory.mktemp("table") / table
    path.write_text(hostile)
    loader = getattr(params, TABLES[table])
    try:
        loader(path)
    except ParameterError as exc:
        assert str(path) in str(exc), str(exc)  # names the file
