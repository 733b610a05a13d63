"""rfpid_common.config_files: parsing YAML the fast way gives what PyYAML's safe_load gives.

What the files may hold and the refusals of bad ones are tested through their users
(test/rfpid_bringup/test_config_refusals.py, test/graph/test_node_alone_refusals.py).
"""

from __future__ import annotations

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st
from repo_paths import CONFIG_DIR

from rfpid_common.config_files import ConfigFileError, parse_yaml, read_yaml

SCALARS = (st.none() | st.booleans() | st.integers(-2**63, 2**63) | st.floats(allow_nan=False)
           | st.text(max_size=20))
DOCUMENTS = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4)
                         | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=20)


@pytest.mark.parametrize("path", sorted(CONFIG_DIR.rglob("*.yaml")), ids=lambda p: str(p.relative_to(CONFIG_DIR)))
def test_every_shipped_file_parses_as_pyyaml_parses_it(path):
    text = path.read_text(encoding="utf-8")
    assert parse_yaml(text) == yaml.safe_load(text)


@given(DOCUMENTS, st.sampled_from([None, True, False]))
def test_any_dumped_document_parses_as_pyyaml_parses_it(doc, flow):
    text = yaml.safe_dump(doc, default_flow_style=flow, allow_unicode=True)
    assert parse_yaml(text) == yaml.safe_load(text)   # (not always doc: PyYAML round-trips NEL, \x85, as a space)


@pytest.mark.parametrize("text, where", [("a: [1, 2\n", "line 2, column 1"), ("a: b: c\n", "line 1, column 5"),
                                         ("a:\n\t- 1\n", "line 2, column 1")])
def test_a_malformed_file_is_refused_with_pyyaml_s_position(tmp_path, text, where):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(yaml.YAMLError) as pure:
        yaml.safe_load(text)
    with pytest.raises(ConfigFileError, match="malformed YAML") as err:
        read_yaml(path)
    mark = pure.value.problem_mark
    assert f"at line {mark.line + 1}, column {mark.column + 1}: {pure.value.problem}" in str(err.value)
    assert where in str(err.value)
