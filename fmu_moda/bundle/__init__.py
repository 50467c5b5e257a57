"""Everything written for the user from one deduction: the bundle.

Modules
-------
writer
    The bundle folder, staged and put in place whole, with its manifest.
outdir
    The bundle folder's guard: its manifest, and the check that fmu-moda
    replaces only a folder it wrote, unchanged.
ssp_system
    The SSP's system as plain data, checked against its FMUs.
ssp
    The SSP of the chosen variants, written.
ssp_read
    The SSP read back: its annotation, default experiment and parameters.
ssp_start
    The SSP at rest: which start values at the operating point it binds
    (the FMI rules), and its default experiment.
units
    Modelica unit strings in SI base units, for the SSP's unit definitions.
ssp_master
    Whether fmpy's SSP master can simulate the SSP (algebraic loops and
    their delayed loop gain), and simulating it.
container
    One FMU of the deduced system (``--container``).
container_front
    The container's front library (``c/container_front.c``): the toolbox's
    runtime without the notices it logs at every instantiation.
simulation_check
    How the SSP in fmpy's master and the container simulate against the
    deduced model, and the step that brings them under 1 %.
simulation_error
    The numerics of that check, without FMI: the error of a step response
    against the deduced model's exact one, and the step predicted for 1 %.
linear_fmu
    ``<system>.linear.fmu``: the deduced linear model as one FMU, built by
    the exporter's :mod:`fmu_moda.modelica.linear_fmu`.
report
    ``deduction.json``, the summary lines and the gates.
model_files
    ``model.json`` and ``model.mat``: the deduced model's matrices, names,
    units and operating point; :func:`~fmu_moda.bundle.model_files.load_model`
    reads it back.
html_report
    ``report.html`` from its Jinja2 templates (``templates/``).
junit
    JUnit XML for CI.
figures
    The progression, the epsilon search, poles and zeros, as PNG files.
bode
    The Bode figure: magnitude, phase and errors over the FROI.
figure_style
    What the figures share: resolution, colours, legends, saving.
drawing
    Draws the figures in worker processes while the bundle is written.

May import the pipeline's results, the state-space layer, the FMI layer, the
exporter (for the linear FMU) and the top-level helpers; nothing of batch or
the command line.
"""
