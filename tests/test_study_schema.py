"""The JSON Schema of study files (fmu_moda.workflow.study_schema): a valid
draft 2020-12 schema, the file shipped for editors equal to ``fmu-moda schema
--study``, the shipped study valid by it (in-process and by check-jsonschema,
the validator a user runs), and the loader refusing what the schema refuses,
in one line that names the file, the line and the key."""

from __future__ import annotations

import fnmatch
import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
import yaml

from fmu_moda.errors import UserError
from fmu_moda.workflow.study import load_study
from fmu_moda.workflow.study_schema import MESSAGES, check_structure, schema
from fmu_moda.workflow.yaml_source import parse_yaml

from study_files import BASE, write

REPOSITORY = Path(__file__).resolve().parents[1]
SHIPPED = REPOSITORY / "workflows"
STUDIES = sorted(SHIPPED.glob("*_study.yaml"))


def test_it_is_a_draft_2020_12_schema_and_the_shipped_file_is_the_printed_one():
    jsonschema.Draft202012Validator.check_schema(schema())
    printed = subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", "schema", "--study"], capture_output=True, text=True, check=True
    ).stdout
    assert json.loads(printed) == schema()
    assert json.loads((SHIPPED / "study.schema.json").read_text()) == schema()
    # The workflow schema is another one.
    workflow = subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", "schema"], capture_output=True, text=True, check=True
    ).stdout
    assert json.loads(workflow)["$id"] != schema()["$id"]


@pytest.mark.parametrize("study", STUDIES, ids=lambda path: path.name)
def test_every_shipped_study_is_valid_and_names_the_schema(study):
    assert list(jsonschema.Draft202012Validator(schema()).iter_errors(yaml.safe_load(study.read_text()))) == []
    assert study.read_text().splitlines()[0] == "# yaml-language-server: $schema=study.schema.json"


def test_check_jsonschema_passes_the_shipped_files_and_refuses_a_broken_study(tmp_path):
    assert STUDIES, "no shipped study"
    workflows = [path for path in sorted(SHIPPED.glob("*.yaml")) if path not in STUDIES]

    def check(schema_file, *files):
        return subprocess.run(
            [sys.executable, "-m", "check_jsonschema", "--schemafile", str(schema_file), *map(str, files)],
            capture_output=True,
            text=True,
        )

    passed = check(SHIPPED / "study.schema.json", *STUDIES)
    assert passed.returncode == 0, passed.stdout + passed.stderr
    passed = check(SHIPPED / "workflow.schema.json", *workflows)
    assert passed.returncode == 0, passed.stdout + passed.stderr
    # Each schema refuses the other kind of file.
    assert check(SHIPPED / "workflow.schema.json", STUDIES[0]).returncode == 1
    assert check(SHIPPED / "study.schema.json", workflows[0]).returncode == 1
    broken = write(tmp_path, STUDIES[0].read_text().replace("num: 5", "num: 0", 1), "broken_study.yaml")
    refused = check(SHIPPED / "study.schema.json", broken)
    assert refused.returncode == 1 and "num" in refused.stdout, refused.stdout + refused.stderr


def test_every_message_of_the_table_belongs_to_a_node_with_that_keyword():
    for pointer, keyword in MESSAGES:
        node = schema()
        for step in pointer.strip("/").split("/") if pointer != "/" else []:
            node = node[step]
        assert keyword in node, (pointer, keyword)


# Each a study the schema refuses and the loader's line about it: the loader
# validates with the schema, so the two cannot disagree.
BROKEN = [
    ("study: x\n", "s.yaml:1: study: give either 'workflows' (a list of workflow files) or 'workflow'"),
    ("study: x\nworkflows: [a.yaml]\nworkflow: b.yaml\n", "s.yaml:1: study: give either 'workflows'"),
    ("workflows: [a.yaml]\n", "s.yaml:1: study: the key 'study' is missing; add it"),
    ("study: ''\nworkflows: [a.yaml]\n", "s.yaml:1: study: must be the study's name, not the text ''"),
    ("study: x\ndescription: [1]\nworkflows: [a.yaml]\n", "s.yaml:2: description: must be a text, not a list"),
    (
        "study: x\nworkflows: [a.yaml]\nvary: {Tire.k_t: [1]}\n",
        "s.yaml:3: vary: applies to one base 'workflow', not to a list of 'workflows'",
    ),
    ("study: x\nworkflows: []\n", "s.yaml:2: workflows: the list is empty; list the workflow files to deduce"),
    (
        "study: x\nworkflows: a.yaml\n",
        "s.yaml:2: workflows: must be a list of workflow files (one '- item' per line), not the text 'a.yaml'",
    ),
    (
        "study: x\nworkflows:\n  - a.yaml\n  - 3\n",
        "s.yaml:4: workflows[1]: must be the path of a workflow file, not the number 3",
    ),
    ("study: x\nworkflow: b.yaml\n", "s.yaml:1: study: the key 'vary' is missing; give the quantities to vary"),
    ("study: x\nworkflow: b.yaml\nvary: {}\n", "s.yaml:3: vary: is empty; give at least one quantity"),
    ("study: x\nworkflow: b.yaml\nvary: {A.k: []}\n", "s.yaml:3: vary.A.k: the list of values is empty"),
    (
        "study: x\nworkflow: b.yaml\nvary:\n  A.k: 5\n",
        "s.yaml:4: vary.A.k: must be a list of values or a range {from: A, to: B, num: N}, not the number 5",
    ),
    (
        "study: x\nworkflow: b.yaml\nvary:\n  A.k: {from: 1, to: 2, num: 2, step: 1}\n",
        "s.yaml:4: vary.A.k.step: unknown key; the keys here are from, to, num, scale",
    ),
    (
        "study: x\nworkflow: b.yaml\nvary:\n  A.k: {from: 1, to: 2, num: 2.5}\n",
        "s.yaml:4: vary.A.k.num: must be a whole number of values, at least 1, not the number 2.5",
    ),
    (
        "study: x\nworkflow: b.yaml\nvary:\n  A.k:\n    from: 0\n    to: 2\n    num: 2\n    scale: log\n",
        "s.yaml:5: vary.A.k.from: 0 must be greater than 0: a log scale needs positive ends",
    ),
    (
        "study: x\nworkflow: b.yaml\nvary: {A.k: [1]}\nsampling: {method: latin-hypercube}\n",
        "s.yaml:4: sampling: the key 'samples' is missing; add it",
    ),
    (
        "study: x\nworkflow: b.yaml\nvary: {A.k: [1]}\nsampling: {method: latin-hypercube, samples: 200000}\n",
        "s.yaml:4: sampling.samples: 200,000 cases, more than the 100,000 a study may have",
    ),
    (
        "study: x\nworkflow: b.yaml\nvary: {A.k: [1]}\nsampling: {method: lhs}\n",
        "s.yaml:4: sampling.method: the text 'lhs' is not a sampling method; use grid or latin-hypercube",
    ),
]


@pytest.mark.parametrize("text, expected", BROKEN)
def test_what_the_schema_refuses_the_loader_says_in_one_line(tmp_path, text, expected):
    assert not jsonschema.Draft202012Validator(schema()).is_valid(yaml.safe_load(text))
    with pytest.raises(UserError) as raised:
        check_structure(parse_yaml(text, "s.yaml"), "s.yaml")
    assert str(raised.value).startswith(expected) and "\n" not in str(raised.value)
    # load_study says the same line, before it reads any workflow.
    path = write(tmp_path, text, "s.yaml")
    with pytest.raises(UserError) as raised:
        load_study(path, build=False)
    assert str(raised.value).startswith(f"{path}:{expected.removeprefix('s.yaml:')}")


def test_a_whole_number_written_as_a_float_is_one(workflows):
    # JSON Schema's integer is a number without a fraction: 3.0 is one, for editors and the loader alike.
    text = f"study: x\nworkflow: {BASE}\nvary:\n  Tire.k_t: {{from: 1.0e5, to: 3.0e5, num: 3.0}}\n"
    assert jsonschema.Draft202012Validator(schema()).is_valid(parse_yaml(text, "s.yaml"))
    assert [case.values["Tire.k_t"] for case in load_study(write(workflows, text)).cases] == [1e5, 2e5, 3e5]


def test_the_editor_mapping_of_the_docs_gives_each_shipped_file_the_schema_it_passes():
    text = (REPOSITORY / "docs" / "workflow-format.md").read_text()
    block = text[text.index('"yaml.schemas": {') : text.index("}\n```", text.index('"yaml.schemas": {')) + 1]
    mapping = json.loads("{" + block + "}")["yaml.schemas"]
    files = sorted(SHIPPED.glob("*.yaml"))

    def matched(patterns, path):  # a file matches a pattern and none of the '!' ones
        patterns = [patterns] if isinstance(patterns, str) else patterns
        relative = path.relative_to(REPOSITORY).as_posix()
        return any(fnmatch.fnmatch(relative, p) for p in patterns if not p.startswith("!")) and not any(
            fnmatch.fnmatch(relative, p[1:]) for p in patterns if p.startswith("!")
        )

    for path in files:
        schemas = [REPOSITORY / name for name, patterns in mapping.items() if matched(patterns, path)]
        assert len(schemas) == 1, (path.name, schemas)
        named = path.read_text().splitlines()[0].removeprefix("# yaml-language-server: $schema=")
        assert schemas[0] == SHIPPED / named  # the settings agree with the file's first line
        data = parse_yaml(path.read_text(), path.name)
        assert jsonschema.Draft202012Validator(json.loads(schemas[0].read_text())).is_valid(data)
