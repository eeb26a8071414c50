"""Loading a trial configuration: validation messages, --set overrides, path resolution."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cabclean.cli.common import ROBOTS_DIR, load_trial_config, resolve_paths
from cabclean.config import (
    ConfigError,
    TrialConfig,
    config_changes,
    config_from_dict,
    configuration_reference,
    dump_config,
    load_config,
    parse_override,
)

CONFIGS_DIR = Path(__file__).parents[1] / "configs"


def write_yaml(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def error_of(path: Path | None, overrides: list[str] | None = None) -> str:
    with pytest.raises(ConfigError) as caught:
        load_trial_config(path, overrides or [])
    message = str(caught.value)
    assert "\n" not in message
    return message


# --- defaults and the shipped examples ---------------------------------------------------------
def test_defaults_validate() -> None:
    assert load_trial_config(None, []) == TrialConfig()


@pytest.mark.parametrize("path", sorted(CONFIGS_DIR.glob("*.yaml")), ids=lambda p: p.name)
def test_example_configs_validate_and_set_only_non_defaults(path: Path) -> None:
    config = load_trial_config(path, [])
    tree = yaml.safe_load(path.read_text())
    assert tree, "an example names at least its surface"
    defaults = TrialConfig().model_dump(mode="json")
    differing = [
        f"{section}.{key}"
        for section, keys in tree.items()
        for key, value in keys.items()
        if defaults[section][key] != value
    ]
    assert differing or path.name == "cab_front.yaml"  # cab_front is the default trial
    assert config.surface.kind == tree["surface"]["kind"]


def test_example_arm7_uses_the_builtin_arm() -> None:
    config = load_trial_config(CONFIGS_DIR / "arm7_plane.yaml", [])
    assert config.robot.mjcf == ROBOTS_DIR / "arm7.xml"
    assert config.robot.mjcf.is_file()


# --- one-line messages that name the key or file -----------------------------------------------
@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("task:\n  forse_n: 3\n", "task.forse_n: unknown key; did you mean task.force_n?"),
        ("tusk:\n  force_n: 3\n", "tusk: unknown key; did you mean task?"),
        ("task:\n  force_n: strong\n", "task.force_n: Input should be a valid number"),
        ("task:\n  force_n: -5\n", "task.force_n: Input should be greater than 0"),
        ("task:\n  speed_m_s: 0\n", "task.speed_m_s: Input should be greater than 0"),
        ("surface:\n  kind: sphere\n", "surface.kind: Input should be"),
        ("task:\n  region: {u_min_m: 1.0, u_max_m: 0.5}\n", "task.region: Value error, u_max_m"),
        ("- a\n- b\n", "the top level must be a mapping"),
    ],
)
def test_bad_values_name_the_key(tmp_path: Path, text: str, expected: str) -> None:
    assert expected in error_of(write_yaml(tmp_path / "bad.yaml", text))


def test_a_patch_above_the_wash_line_is_refused() -> None:
    message = error_of(None, ["task.scope=patch", "surface.wash_line_m=1.0"])
    assert "task.region.v_max_m" in message and "wash_line_m" in message


def test_a_patch_lower_than_the_pad_is_refused() -> None:
    message = error_of(None, ["task.patch_max_height_m=0.08"])
    assert "task.patch_max_height_m" in message and "tool.pad_width_m" in message


def test_a_whole_front_job_ignores_the_patch_region() -> None:
    config = load_config(None, ["surface.wash_line_m=1.0"])
    assert config.task.scope == "front" and config.task.region.v_max_m > 1.0


def test_malformed_yaml_names_the_file_and_line(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / "broken.yaml", "task:\n  force_n: [1, 2\nsim: {}\n")
    message = error_of(path)
    assert str(path) in message and "malformed YAML at line" in message


def test_missing_file_is_named(tmp_path: Path) -> None:
    path = tmp_path / "nowhere.yaml"
    assert str(path) in error_of(path)


def test_binary_file_is_a_config_error(tmp_path: Path) -> None:
    path = tmp_path / "binary.yaml"
    path.write_bytes(b"\xff\xfe\x00task")
    assert str(path) in error_of(path)


# --- --set -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("task.force_n=25", ("task.force_n", 25)),
        ("task.force_n = 25.5", ("task.force_n", 25.5)),
        ("robot.home_q=[0, 1.5, -1]", ("robot.home_q", [0, 1.5, -1])),
        ("robot.mjcf=", ("robot.mjcf", None)),
        ("robot.mjcf=a=b.xml", ("robot.mjcf", "a=b.xml")),
        ("surface.kind=plane", ("surface.kind", "plane")),
        ("output.report=false", ("output.report", False)),
    ],
)
def test_parse_override(text: str, expected: tuple[str, Any]) -> None:
    assert parse_override(text) == expected


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("task.force_n", "--set 'task.force_n': expected key.path=value"),
        ("=3", "expected key.path=value"),
        ("task.force_n=[1,", "--set task.force_n: value is not valid YAML"),
        ("task.force_n.deep=1", "task.force_n"),
        ("task.forse_n=1", "task.forse_n: unknown key; did you mean task.force_n?"),
    ],
)
def test_bad_overrides_name_the_key(override: str, expected: str) -> None:
    assert expected in error_of(None, [override])


@pytest.mark.parametrize(
    ("override", "nearest"),
    [
        ("robot.rail.strat_m=[-0.8, -1.5, 1.02]", "robot.rail.start_m"),
        ("task.region.u_mn_m=0.5", "task.region.u_min_m"),
        ("contrl.force_kp=0.2", "control"),
    ],
)
def test_a_mistyped_key_is_told_the_nearest_known_key(override: str, nearest: str) -> None:
    assert error_of(None, [override]).endswith(f"unknown key; did you mean {nearest}?")


def test_a_key_near_no_known_key_gets_no_suggestion() -> None:
    assert error_of(None, ["task.zzzzzzzz=1"]) == "task.zzzzzzzz: unknown key"


def test_overrides_apply_on_top_of_the_file_in_order(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / "c.yaml", "task:\n  force_n: 12\n  speed_m_s: 0.05\n")
    config = load_trial_config(path, ["task.force_n=30", "task.force_n=35"])
    assert config.task.force_n == 35.0
    assert config.task.speed_m_s == 0.05


def test_overrides_leave_the_callers_tree_alone() -> None:
    tree: dict[str, Any] = {"task": {"force_n": 10.0}}
    config_from_dict(tree, ["task.force_n=30"])
    assert tree == {"task": {"force_n": 10.0}}


# --- path resolution ---------------------------------------------------------------------------
@pytest.fixture
def arm_copy(tmp_path: Path) -> Path:
    """arm7.xml copied into tmp/models/ (a file the tests can reach by relative paths)."""
    path = tmp_path / "models" / "my_arm.xml"
    path.parent.mkdir()
    shutil.copy(ROBOTS_DIR / "arm7.xml", path)
    return path


def test_relative_path_in_a_file_is_relative_to_the_file(
    tmp_path: Path, arm_copy: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = write_yaml(tmp_path / "models" / "c.yaml", "robot:\n  mjcf: my_arm.xml\n")
    monkeypatch.chdir(tmp_path)  # not the file's folder
    assert load_trial_config(path, []).robot.mjcf == arm_copy


def test_relative_path_in_a_set_is_relative_to_the_current_directory(
    tmp_path: Path, arm_copy: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = write_yaml(tmp_path / "elsewhere" / "c.yaml", "task:\n  force_n: 15\n")
    monkeypatch.chdir(tmp_path)
    for override in ("robot.mjcf=models/my_arm.xml", "robot={mjcf: models/my_arm.xml}"):
        assert load_trial_config(path, [override]).robot.mjcf == arm_copy


def test_surface_file_is_resolved_too(tmp_path: Path) -> None:
    depth = tmp_path / "maps" / "depth.npy"
    depth.parent.mkdir()
    depth.write_bytes(b"")
    path = write_yaml(
        tmp_path / "maps" / "c.yaml", "surface:\n  kind: heightmap\n  file: depth.npy\n"
    )
    assert load_trial_config(path, []).surface.file == depth


def test_builtin_arms_resolve_to_the_shipped_models() -> None:
    for name in ("ur10e", "arm7"):
        config = load_trial_config(None, [f"robot.mjcf=builtin:{name}"])
        assert config.robot.mjcf == ROBOTS_DIR / f"{name}.xml"


def test_unknown_builtin_lists_the_builtins() -> None:
    message = error_of(None, ["robot.mjcf=builtin:ur5"])
    assert message.startswith("robot.mjcf: no built-in arm 'ur5'")
    assert "builtin:arm7" in message and "builtin:ur10e" in message


def test_missing_model_file_names_the_key_and_the_resolved_path(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / "c.yaml", "robot:\n  mjcf: missing.xml\n")
    assert error_of(path) == f"robot.mjcf: no such file {tmp_path / 'missing.xml'}"


def test_resolved_config_round_trips(tmp_path: Path) -> None:
    overrides = ["task.force_n=27.5", "robot.mjcf=builtin:arm7", "faults.dropout_mode=nan"]
    config = load_trial_config(CONFIGS_DIR / "arm7_plane.yaml", overrides)
    saved = write_yaml(tmp_path / "elsewhere" / "config.yaml", dump_config(config))
    assert load_trial_config(saved, []) == config
    assert load_config(saved) == config


# --- the keys that differ from the defaults ------------------------------------------------------
CHANGED = [  # (example, overrides): an optional section, lists, paths, a null and a value set
    ("rail.yaml", ["task.force_n=27.5"]),
    ("arm7_plane.yaml", ["faults.dropout_mode=nan", "prior.plan_radius_m=4.0"]),
    ("plane.yaml", ["task.surface_depth_m=0.02"]),
]


@pytest.mark.parametrize(("example", "overrides"), CHANGED, ids=[e for e, _ in CHANGED])
def test_the_changed_keys_give_the_configuration_back(example: str, overrides: list[str]) -> None:
    config = load_trial_config(CONFIGS_DIR / example, overrides)
    assert config_from_dict(config_changes(config)) == config


def test_the_changed_keys_leave_out_those_at_their_defaults() -> None:
    config = load_config(None, ["task.force_n=20", "task.speed_m_s=0.25"])  # 20 N: the default
    assert config_changes(config) == {"task": {"speed_m_s": 0.25}}


def test_a_kept_key_is_written_at_its_default_too() -> None:
    config = load_config(None, ["surface.kind=plane"])
    assert config_changes(config, keep=["task.force_n"]) == {
        "surface": {"kind": "plane"},
        "task": {"force_n": 20.0},
    }


# --- never another exception -------------------------------------------------------------------
def _dotted_keys(tree: dict[str, Any], prefix: str = "") -> list[str]:
    keys = []
    for key, value in tree.items():
        keys.append(prefix + key)
        if isinstance(value, dict):
            keys.extend(_dotted_keys(value, f"{prefix}{key}."))
    return keys


KNOWN_KEYS = _dotted_keys(TrialConfig().model_dump())
SECTIONS = sorted({key.split(".")[0] for key in KNOWN_KEYS})
keys = st.sampled_from(KNOWN_KEYS) | st.text(max_size=12)
scalars = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats()
    | st.text(max_size=20)
    | st.sampled_from(["builtin:arm7", "builtin:x", "plane", "../x.xml", "a\x00b", "-1"])
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(st.sampled_from(KNOWN_KEYS) | st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
trees = st.dictionaries(st.sampled_from(SECTIONS) | st.text(max_size=8), values, max_size=4)
override_texts = st.builds(lambda key, raw: f"{key}={raw}", keys, st.text(max_size=20)) | st.text(
    max_size=30
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree=trees, overrides=st.lists(override_texts, max_size=3))
def test_any_tree_and_overrides_give_a_config_or_a_config_error(
    tree: dict[str, Any], overrides: list[str]
) -> None:
    try:
        config = resolve_paths(config_from_dict(tree, overrides), Path.cwd(), overrides)
    except ConfigError:
        return
    assert isinstance(config, TrialConfig)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    text=st.text(max_size=200) | trees.map(lambda tree: yaml.safe_dump(tree, allow_unicode=True))
)
def test_any_yaml_text_gives_a_config_or_a_config_error(tmp_path: Path, text: str) -> None:
    path = write_yaml(tmp_path / "any.yaml", text)
    try:
        config = load_trial_config(path, [])
    except ConfigError:
        return
    assert isinstance(config, TrialConfig)


def test_the_configuration_reference_in_docs_lists_every_key_as_it_is() -> None:
    doc = (Path(__file__).parents[1] / "docs" / "configuration.md").read_text()
    regenerate = (
        "docs/configuration.md is stale: python -c 'from cabclean.config import "
        'configuration_reference as c; print(c(), end="")\' > docs/configuration.md'
    )
    assert doc == configuration_reference(), regenerate
    assert "| `soil.pressure_threshold_pa` | `1000.0` |" in doc  # a key, its default, as set
