"""
Hostile YAML files (issue 22).

A size cap and an alias-expansion bound for every file the suite reads, quoted numbers refused by
name, and one range rule for a run's duration.
"""
import time

import pytest
import yaml

from hydro_common import safe_yaml
from hydro_plant import durations, parameters, system
from hydro_ros import node_runner
from hydro_plant import scenario as S
from hydro_plant.parameters import ParameterError

NOMINAL = ("params: keel_vo70\nduration: 8.0\n"
           "trajectory: {kind: tack, start_deg: 30, end_deg: -30, start_time: 0.5, "
           "move_time: 8.0}\ntruth: {payload_factor: 1.0}\nnoise: {enabled: true, seed: 1}\n")


def laughs(levels: int = 7) -> str:
    """
    Return a "billion laughs": anchors `l0` ..

    `l<levels>`, each nine aliases of the one before; the last expands to 9**levels strings (here
    4.8 million, over the bound of 4 Mi).
    """
    text = 'l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n'
    for i in range(1, levels):
        text += f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]\n"
    return text


def bomb_under(key: str, levels: int = 7) -> str:
    """
    Return a mapping document with the laughs hidden in `key`.

    The anchors are in a list of their own.
    """
    anchors = laughs(levels).replace("\n", "\n    ").rstrip()
    return f"{key}:\n  - {anchors}\n  - *l{levels - 1}\n"


def test_the_bomb_helper_really_expands_past_the_bound():
    doc = yaml.safe_load(bomb_under("description", 3))          # small enough to build in full
    assert len(doc["description"][1]) == 9 and len(doc["description"][1][0][0]) == 9
    assert 9 ** 7 * len("lol") > safe_yaml.MAX_EXPANDED


def test_a_billion_laughs_in_a_scenario_description_is_refused_at_once(tmp_path):
    path = tmp_path / "laughs.yaml"
    path.write_text(NOMINAL + bomb_under("description"))
    started = time.monotonic()
    with pytest.raises(ParameterError, match="aliases expand it beyond 4,194,304") as err:
        S.load(path)
    assert time.monotonic() - started < 1.0
    assert str(path) in str(err.value) and len(str(err.value).splitlines()) == 1


def test_a_scenario_over_the_size_cap_is_refused_before_it_is_parsed(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text(NOMINAL + "junk: \"" + "x" * (safe_yaml.MAX_FILE_BYTES + 1) + "\"\n")
    with pytest.raises(ParameterError, match="larger than 1024 KiB"):
        S.load(path)


def test_a_recursive_alias_is_refused(tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text(NOMINAL + "description: &d [1, *d]\n")
    with pytest.raises(ParameterError, match="recursive alias"):
        S.load(path)


def test_bombs_in_a_parameter_set_an_arm_set_and_a_node_parameter_file_are_refused(tmp_path):
    bomb = bomb_under("description")
    keel = tmp_path / "keel.yaml"
    keel.write_text((parameters.PARAMS_DIR / "keel_vo70.yaml").read_text() + bomb)
    with pytest.raises(ParameterError, match=f"parameter file {keel}: its aliases expand"):
        parameters.load(keel)
    crane = tmp_path / "crane.yaml"
    crane.write_text((system.ARMS_DIR / "crane_knuckle_boom.yaml").read_text() + bomb)
    with pytest.raises(ParameterError, match="parameter file .*: its aliases expand"):
        system.load(crane)
    node_params = tmp_path / "plant.yaml"
    node_params.write_text("plant:\n  ros__parameters:\n    mode: lockstep\n" + bomb_under("x"))
    argv = ["plant_node", "--ros-args", "--params-file", str(node_params)]
    with pytest.raises(ValueError, match="its aliases expand"):
        node_runner.check_params_files(argv)


def test_numbers_are_read_as_yaml_1_2_writes_them_and_quoted_ones_stay_strings():
    doc = safe_yaml.loads("a: 1.05e5\nb: 1e9\nc: 2E-3\nd: '0.2'\ne: 7\nf: .5\ng: 1e\n")
    assert doc == {"a": 105000.0, "b": 1e9, "c": 0.002, "d": "0.2", "e": 7, "f": 0.5, "g": "1e"}


@pytest.mark.parametrize("edit, message", [
    (("duration: 8.0", 'duration: "0.2"'), "'duration' must be a number of seconds, got '0.2'"),
    (("payload_factor: 1.0", 'payload_factor: "1.3"'),
     "'truth.payload_factor' must be a number, got '1.3'"),
    (("seed: 1", "seed: '1'"), "'noise.seed' must be a number, got '1'"),
])
def test_quoted_numbers_in_a_scenario_are_refused_with_the_key_named(tmp_path, edit, message):
    assert edit[0] in NOMINAL
    path = tmp_path / "quoted.yaml"
    path.write_text(NOMINAL.replace(edit[0], edit[1], 1))
    with pytest.raises(S.ScenarioError, match=message.replace("(", r"\(")):
        S.load(path)


def test_a_quoted_number_in_a_parameter_set_is_refused_with_the_key_named(tmp_path):
    text = (parameters.PARAMS_DIR / "keel_vo70.yaml").read_text()
    assert "keel_mass: {value: 7000.0," in text
    path = tmp_path / "quoted.yaml"
    path.write_text(text.replace("keel_mass: {value: 7000.0,", 'keel_mass: {value: "7000.0",'))
    message = "parameter 'keel_mass' must be a number in kg, got '7000.0'"
    with pytest.raises(ParameterError, match=message):
        parameters.load(path)


@pytest.mark.parametrize("duration, control_period, message", [
    (float("inf"), None, "inf s is out of range"),
    (1e-9, None, "1e-09 s is out of range [0.001, 100000] s"),
    (1e9, None, "1e+09 s is out of range"),
    (0.001, 0.05, "is 0 control steps of 0.05 s"),
    (20000.0, 0.001, "is 2e+07 control steps"),
])
def test_one_range_rule_for_durations(duration, control_period, message):
    with pytest.raises(ParameterError) as err:
        durations.check_duration("--duration", duration, control_period)
    assert message in str(err.value) and str(err.value).startswith("--duration = ")
    assert durations.check_duration("--duration", 3600.0, 0.002) == 3600.0


@pytest.mark.parametrize("duration, message", [
    (".inf", "'duration' = inf s is out of range"),
    ("0.0001", "'duration' = 0.0001 s is out of range"),
])
def test_the_scenario_files_follow_the_same_rule(tmp_path, duration, message):
    path = tmp_path / "short.yaml"
    path.write_text(NOMINAL.replace("duration: 8.0", f"duration: {duration}", 1))
    with pytest.raises(S.ScenarioError, match=message):
        S.load(path)
    path.write_text(NOMINAL.replace("duration: 8.0", "duration: 0.01") + "control_period: 0.05\n")
    with pytest.raises(S.ScenarioError, match="'duration' = 0.01 s is 0 control steps of 0.05 s"):
        S.load(path)
