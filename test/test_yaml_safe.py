"""YAML bombs and bounded messages (issue 19): every YAML file the package reads goes
through ``yaml_safe``, which refuses a document whose aliases expand beyond a bound while it
composes it (the work is linear in the text), and a params file with any alias (rcl refuses
every one); ``shown()`` never builds the whole repr of a huge value."""

from __future__ import annotations

import pytest
import yaml

from sdf_rotation_ros import yaml_safe
from sdf_rotation_ros.config import ConfigError, load_params_file
from sdf_rotation_ros.core.checks import shown
from sdf_rotation_ros.montecarlo.campaign import CampaignError, load_campaign
from sdf_rotation_ros.ros.startup import unapplied_section


def list_bomb(levels: int = 9, key: str = "") -> str:
    """Billion laughs: level k is 10 aliases of level k - 1 (10^levels scalars)."""
    lines = [f"{key}a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for k in range(1, levels):
        lines.append(f"{key}a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 10) + "]")
    return "\n".join(lines) + "\n"


def mapping_bomb(levels: int = 9, indent: str = "") -> str:
    """The same with mappings: what ``flatten`` (params files) walks key by key."""
    lines = [f"{indent}m0: &m0 {{" + ", ".join(f"k{j}: 1" for j in range(10)) + "}"]
    for k in range(1, levels):
        lines.append(f"{indent}m{k}: &m{k} {{"
                     + ", ".join(f"k{j}: *m{k - 1}" for j in range(10)) + "}")
    return "\n".join(lines) + "\n"


class CountingLoader(yaml_safe.SafeLoader):
    composed = 0

    def compose_node(self, parent, index):
        CountingLoader.composed += 1
        return super().compose_node(parent, index)


@pytest.mark.parametrize("text", [list_bomb(), mapping_bomb(), list_bomb(30)])
def test_an_alias_bomb_is_refused_while_composed_in_linear_work(text):
    CountingLoader.composed = 0
    with pytest.raises(yaml_safe.YamlBombError) as info:
        yaml_safe.safe_load(text, CountingLoader)
    message = str(info.value)
    assert "expands to more than" in message and len(message) < 200 and "\n" not in message
    # composed node by node as written: no more nodes than the text has tokens
    assert CountingLoader.composed <= len(text.split()) * 2


def test_ordinary_documents_and_small_aliases_read_as_yaml_safe_load_reads_them():
    text = "a: &x [1, 2.5, {b: c}]\nd: *x\ne: !!str 5\nf: 1.0e+3\n"
    assert yaml_safe.safe_load(text) == yaml.safe_load(text)
    with pytest.raises(yaml_safe.YamlBombError, match="recursive alias"):
        yaml_safe.safe_load("a: &a [1, *a]\n")
    with pytest.raises(yaml_safe.YamlBombError, match="not allowed"):
        yaml_safe.safe_load(text, yaml_safe.NoAliasLoader)


def params(tmp_path, body: str):
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n" + body)
    return str(path)


def test_a_params_file_bomb_or_any_alias_is_one_short_line(tmp_path):
    """Before: load_params_file composed the bomb, then flatten() walked 10^9 keys."""
    bomb = params(tmp_path, mapping_bomb(indent="    "))
    with pytest.raises(ConfigError) as info:
        load_params_file(bomb)
    message = str(info.value)
    assert "not valid YAML" in message and "alias" in message
    assert "\n" not in message and len(message) < 400
    one = params(tmp_path, "    inertia: &i [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]\n"
                           "    sun_direction: *i\n")
    with pytest.raises(ConfigError, match="rcl's parameter parser refuses every alias"):
        load_params_file(one)
    # the node's own look at a params file (which section applies) leaves it to rcl
    assert unapplied_section(bomb, "/attitude_sim", {"attitude_sim"}) is None


def test_a_campaign_bomb_is_one_short_line(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("params_file: p.yaml\nduration: 1.0\nruns: 2\n" + mapping_bomb(9)
                    .replace("m", "x_m"))
    with pytest.raises(CampaignError) as info:
        load_campaign(str(path))
    message = str(info.value)
    assert "expands to more than" in message and "\n" not in message and len(message) < 400


class Counted:
    """An element whose repr counts its calls."""

    calls = 0

    def __repr__(self) -> str:
        Counted.calls += 1
        return "Counted()"


def test_shown_never_builds_a_huge_repr():
    """Before: shown() called repr() on the whole value, then clipped it: a million
    elements were each repr'd, a 10^9-element alias bomb never finished, an integer of
    more than 4300 digits raised ValueError."""
    Counted.calls = 0
    text = shown([Counted()] * 1_000_000)
    assert Counted.calls <= 10 and len(text) < 100 and text.endswith("(cut)")
    level = [1] * 10
    for _ in range(9):
        level = [level] * 10  # 10^10 numbers, 10 objects per level
    assert len(shown(level)) < 100
    assert "5000 digits" in shown(10**5000)
    deep: list = []
    for _ in range(100_000):
        deep = [deep]
    assert shown(deep).endswith("(cut)")
    # small values: exactly the clipped repr, as before
    for v in ([1.0, 2.0], {"a": (1, None)}, "x" * 100, -(2**80), 12345678901234567890**50):
        r = repr(v)
        assert shown(v) == (r if len(r) <= 64 else f"{r[:64]}… ({len(r)} characters)")
