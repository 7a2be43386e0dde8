"""The one YAML reader: the same values as PyYAML's safe loader on our files, every limit hit while reading."""

from pathlib import Path

import pytest
import yaml

from arrt_mav.safe_yaml import YamlInputError, YamlLimits, excerpt, load_yaml_file

REPO = Path(__file__).resolve().parents[1]


def write(tmp_path: Path, text: str, name: str = "f.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_every_shipped_yaml_file_reads_as_the_safe_loader_reads_it():
    files = sorted([*REPO.glob("missions/*.yaml"), *REPO.glob("obstacles/*.yaml"), *REPO.glob("systemd/*.yaml")])
    assert len(files) > 30
    for path in files:
        assert load_yaml_file(path) == yaml.safe_load(path.read_text()), path


def test_scalars_resolve_as_yaml_1_1_and_yaml_1_2_numbers_are_numbers(tmp_path):
    text = ("a: 1\nb: -2.5\nc: 010\nd: 1_000\ne: yes\nf: ~\ng: '7'\nh: 1.0e9\ni: 1e-3\nj: 2.5E+2\nk: uav1\n"
            "l: 0x1F\nm: .inf\nn: 2024-01-01\no: '1.0e9'\n")
    data = load_yaml_file(write(tmp_path, text))
    assert data == {"a": 1, "b": -2.5, "c": 8, "d": 1000, "e": True, "f": None, "g": "7", "h": 1.0e9, "i": 1e-3,
                    "j": 250.0, "k": "uav1", "l": 31, "m": float("inf"), "n": "2024-01-01", "o": "1.0e9"}
    assert type(data["h"]) is float and type(data["a"]) is int


@pytest.mark.parametrize("text, fragment", [
    ("a: &x [1, 2]\nb: *x\n", "line 1 (a): anchors (&x) and aliases are not allowed"),
    ("a: 1\nb: *x\n", "line 2 (b): aliases (*x) are not allowed"),
    ("name: a\nid: 2\nname: b\n", "line 3: duplicate key 'name' (first at line 1)"),
    ("planner: {population: 4}\nx: 1\nplanner: {population: 5}\n", "line 3: duplicate key 'planner' (first at line 1)"),
    ("a: !!python/object:os.system {}\n", "line 1 (a): the tag 'tag:yaml.org,2002:python/object:os.system' is not allowed"),
    ("a: !!binary aGk=\n", "is not allowed here"),
    ("a: 1\n---\nb: 2\n", "line 2: a second YAML document; one per file"),
    ("? [1, 2]\n: 3\n", "a list or mapping as a key is not allowed"),
    ("a: [1, 2\n", "malformed YAML at line 2"),
])
def test_refused_constructs_name_the_file_and_line(tmp_path, text, fragment):
    with pytest.raises(YamlInputError) as err:
        load_yaml_file(write(tmp_path, text))
    assert str(err.value).startswith(f"{tmp_path / 'f.yaml'}: ")
    assert fragment in str(err.value)


def test_an_alias_bomb_is_refused_at_its_first_anchor_without_expanding(tmp_path):
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 9)}]" for i in range(8)]
    with pytest.raises(YamlInputError, match=r"line 1 \(a\): anchors"):
        load_yaml_file(write(tmp_path, "\n".join(lines) + "\ngoal: *i\n"))


@pytest.mark.parametrize("depth, fragment", [(33, r"line 1 \(a(\[0\]){25}\[\.\.\.\): nested more than 32 levels deep"),
                                             (20_000, "exceeded maximum nesting depth")])  # libyaml's own stop
def test_deep_nesting_is_refused_without_recursion(tmp_path, depth, fragment):
    with pytest.raises(YamlInputError, match=fragment):
        load_yaml_file(write(tmp_path, "a: " + "[" * depth + "]" * depth + "\n"))


def test_nesting_within_the_limit_reads(tmp_path):
    assert load_yaml_file(write(tmp_path, "[" * 32 + "]" * 32)) == eval("[" * 32 + "]" * 32)


def test_size_values_items_and_scalar_limits(tmp_path):
    small = YamlLimits(max_bytes=100, max_values=10, max_items=3, max_scalar_chars=5)
    with pytest.raises(YamlInputError, match=r"f.yaml: 101 bytes is above the limit of 100 bytes"):
        load_yaml_file(write(tmp_path, "#" * 101), small)
    with pytest.raises(YamlInputError, match=r"line 1: more than 3 items in one list"):
        load_yaml_file(write(tmp_path, "[1, 2, 3, 4]"), small)
    with pytest.raises(YamlInputError, match=r"line 1: more than 3 keys in one mapping"):
        load_yaml_file(write(tmp_path, "{a: 1, b: 2, c: 3, d: 4}"), small)
    with pytest.raises(YamlInputError, match=r"more than 10 values in the file"):
        load_yaml_file(write(tmp_path, "[[1, 2], [3, 4], [5, 6], [7]]"), small)
    with pytest.raises(YamlInputError, match=r"a value of 6 characters is above the limit of 5"):
        load_yaml_file(write(tmp_path, "abcdef"), small)
    assert load_yaml_file(write(tmp_path, "[[1, 2], [3]]"), small) == [[1, 2], [3]]


def test_files_that_are_no_yaml_text(tmp_path):
    with pytest.raises(YamlInputError, match="file not found"):
        load_yaml_file(tmp_path / "missing.yaml")
    with pytest.raises(YamlInputError, match="is a folder, not a YAML file"):
        load_yaml_file(tmp_path)
    with pytest.raises(YamlInputError, match="not a regular file"):
        load_yaml_file("/dev/zero")
    (tmp_path / "bin.yaml").write_bytes(b"a: \xff\xfe\n")
    with pytest.raises(YamlInputError, match="not UTF-8 text"):
        load_yaml_file(tmp_path / "bin.yaml")
    assert load_yaml_file(write(tmp_path, "")) is None


def test_excerpt_keeps_messages_short():
    assert excerpt("x" * 1000).endswith("...") and len(excerpt("x" * 1000)) == 60
    assert excerpt(list(range(10**5))) == "<a list of 100000 items>"
    assert excerpt([1, 2]) == "[1, 2]"
