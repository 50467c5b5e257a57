"""Tests of study files (fmu_moda.workflow.study): every bad study file is a one-line message."""

import pytest

from fmu_moda.errors import UserError
from fmu_moda.workflow.study import load_study

from study_files import BASE, write


@pytest.mark.parametrize(
    "text, message",
    [
        ("study: x\nworkflow: nowhere.yaml\nvary: {Tire.k_t: [1]}\n", r"nowhere\.yaml: no such workflow file"),
        ("study: x\n", r"study\.yaml:1: study: give either 'workflows' .* or 'workflow'"),
        ("study: x\nworkflows: [a.yaml]\nworkflow: b.yaml\n", r"give either 'workflows'"),
        (
            "study: x\nworkflows: [" + BASE + "]\nvary: {Tire.k_t: [1]}\n",
            r"study\.yaml:3: vary: applies to one base 'workflow'",
        ),
        (
            "study: x\nworkflow: " + BASE + "\n",
            r"study\.yaml:1: study: the key 'vary' is missing; give the quantities to vary",
        ),
        (
            "study: x\nworkflow: " + BASE + "\nvary: {Tire.k_t: [1]}\nsamplng: grid\n",
            r"study\.yaml:4: samplng: unknown key \(did you mean sampling\?\)",
        ),
        (
            "study: x\nworkflow: "
            + BASE
            + "\nvary: {Tire.k_t: [1, 2]}\nsampling: {method: latin-hypercube, samples: 3}\n",
            r"study\.yaml:4: sampling: latin-hypercube samples ranges, and Tire\.k_t is a list",
        ),
        (
            "study: x\nworkflow: " + BASE + "\nvary: {Tire.k_t: [1]}\nsampling: random\n",
            r"sampling: the text 'random' is not a sampling",
        ),
        ("- a list\n", r"study\.yaml: is not a study file"),
    ],
)
def test_bad_study_files_are_one_line_each(workflows, text, message):
    with pytest.raises(UserError, match=message) as raised:
        load_study(write(workflows, text))
    assert "\n" not in str(raised.value)
