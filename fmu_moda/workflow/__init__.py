"""Workflow files: what the user asks for, read and checked.

The first stage of the pipeline. A workflow file (YAML 1.2) names the
components, their ranks as FMU variants, the connections, the inputs and
outputs of interest and the frequency range of interest (FROI); a study file
varies a workflow's parameters for ``fmu-moda batch``.

Modules
-------
yaml_source
    Bounded YAML 1.2 reading with line numbers for every message.
schema
    The JSON Schema of workflow files and its checking.
spec
    The data of a workflow: components, variants, connections, the
    operating point and the validated :class:`~fmu_moda.workflow.spec.WorkflowSpec`.
interfaces
    The FMUs' interfaces read once each, and the components' parameters and
    signals checked against them.
loader
    From a workflow file to a :class:`~fmu_moda.workflow.spec.WorkflowSpec`.
study_sampling
    What a study varies, and its cases' values: the grid or a Latin hypercube.
study_cases
    The cases of a study, their ids, and the per-case workflows of a base workflow.
study_schema
    The JSON Schema of study files and its checking.
study
    Study files: a workflow and the parameter ranges of its cases.

May import the state-space layer (:mod:`fmu_moda.moda`, for its defaults
and names), the FMI layer (:mod:`fmu_moda.fmu`) and the exporter
(:mod:`fmu_moda.modelica`, to build example variants from source), and the
top-level helpers; nothing of the pipeline, the bundle or batch.
"""
