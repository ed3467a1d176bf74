from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from pipeline.config import Config, ConfigError, apply_patch, config_keys, deep_merge, load_config

ROOT = Path(__file__).resolve().parents[2]


def test_config_yaml_documents_the_defaults() -> None:
    # config.yaml is the documented reference: it must say exactly what the code defaults to...
    assert load_config(ROOT / "config.yaml") == Config()
    # ...and name every key.
    data = yaml.safe_load((ROOT / "config.yaml").read_text())
    missing = []
    for key in config_keys():
        node = data
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                missing.append(key)
                break
            node = node[part]
    assert not missing


def test_missing_file_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nope\.yaml.*cannot read"):
        load_config(tmp_path / "nope.yaml")


def test_bad_yaml_is_a_clear_error(tmp_path: Path) -> None:
    p = tmp_path / "c.yaml"
    p.write_text("skin: [unclosed\n")
    with pytest.raises(ConfigError, match="bad YAML"):
        load_config(p)


@pytest.mark.parametrize(
    ("text", "loc"),
    [
        ("skin:\n  depth:\n    near_m: 3.0\n    far_m: 1.0\n", "skin.depth"),
        ("skin:\n  ycbcr:\n    cr: [180, 120]\n", "skin.ycbcr.cr"),
        ("skin:\n  colour_space: hsv\n", "skin.colour_space"),
        ("selector:\n  switch_distance_m: -1\n", "selector.switch_distance_m"),
        ("skin:\n  stride: two\n", "skin.stride"),
        ("skin:\n  cluster:\n    min_points: 100\n    max_points: 10\n", "skin.cluster"),
        ("robot:\n  position_m: [.nan, 0, 0]\n", "robot.position_m.0"),
    ],
)
def test_invalid_fields_are_named(tmp_path: Path, text: str, loc: str) -> None:
    p = tmp_path / "c.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(p)
    assert any(e["loc"] == loc for e in info.value.errors), info.value.errors


def test_empty_file_gives_defaults(tmp_path: Path) -> None:
    p = tmp_path / "c.yaml"
    p.write_text("# nothing\n")
    assert load_config(p) == Config()


def test_deep_merge_merges_mappings_and_replaces_the_rest() -> None:
    base = {"a": {"b": 1, "c": [1, 2]}, "d": 3}
    assert deep_merge(base, {"a": {"c": [9]}}) == {"a": {"b": 1, "c": [9]}, "d": 3}
    assert base == {"a": {"b": 1, "c": [1, 2]}, "d": 3}  # untouched


def test_patch_is_all_or_nothing() -> None:
    cfg = Config()
    new = apply_patch(cfg, {"skin": {"ycbcr": {"cr": [140, 170]}}})
    assert new.skin.ycbcr.cr == (140.0, 170.0)
    assert new.skin.ycbcr.cb == cfg.skin.ycbcr.cb
    with pytest.raises(ConfigError) as info:
        apply_patch(cfg, {"skin": {"ycbcr": {"cr": [140, 170]}, "depth": {"near_m": 5.0}}})
    assert [e["loc"] for e in info.value.errors] == ["skin.depth"]
    assert cfg == Config()  # frozen: the running snapshot never changes


def test_patch_rejects_unknown_keys_and_non_objects() -> None:
    with pytest.raises(ConfigError, match=r"skin\.bogus"):
        apply_patch(Config(), {"skin": {"bogus": 1}})
    with pytest.raises(ConfigError, match="JSON object"):
        apply_patch(Config(), [1, 2])


def test_replay_needs_a_path() -> None:
    with pytest.raises(ConfigError, match=r"source\.path"):
        apply_patch(Config(), {"source": {"kind": "replay"}})
