"""Tests of the library's log lines and the command line's handler (fmu_moda.logs)."""

import logging
import os
import subprocess
import sys

import pytest

from fmu_moda import logs


def test_progress_lines_are_printed_one_per_record_with_control_characters_escaped(capsys):
    with logs.print_to_stderr():
        logging.getLogger("fmu_moda.pipeline.deduction").info("linearised \x1b[2JTire.fmu:\nrank 1")
        logging.getLogger("fmu_moda.bundle.writer").info("wrote %s", "a.ssp")
        logging.getLogger("fmu_moda.bundle.ssp_master").warning("Tire: a warning of the FMU")
    assert capsys.readouterr().err == ("linearised \\x1b[2JTire.fmu: rank 1\nwrote a.ssp\nTire: a warning of the FMU\n")


def test_quiet_prints_warnings_but_no_progress(capsys):
    with logs.print_to_stderr(quiet=True):
        logging.getLogger("fmu_moda.pipeline.deduction").info("linearised Tire.fmu")
        logging.getLogger("fmu_moda.bundle.ssp_master").warning("Tire: a warning of the FMU")
    assert capsys.readouterr().err == "Tire: a warning of the FMU\n"


def test_verbose_prints_the_debug_lines_too(capsys):
    for verbose, quiet, expected in [
        (True, False, "a detail\nlinearised Tire.fmu\n"),
        (False, False, "linearised Tire.fmu\n"),
        (True, True, ""),  # quiet wins
    ]:
        with logs.print_to_stderr(quiet=quiet, verbose=verbose):
            logging.getLogger("fmu_moda.bundle.simulation_check").debug("a detail")
            logging.getLogger("fmu_moda.pipeline.deduction").info("linearised Tire.fmu")
        assert capsys.readouterr().err == expected


def test_the_handler_is_gone_after_the_block_and_the_level_restored(capsys):
    logger = logging.getLogger(logs.LOGGER)
    handlers, level = list(logger.handlers), logger.level
    with logs.print_to_stderr():
        assert len(logger.handlers) == len(handlers) + 1
    assert logger.handlers == handlers and logger.level == level
    logging.getLogger("fmu_moda.pipeline.deduction").info("not printed")
    logging.getLogger("fmu_moda.bundle.ssp_master").warning("not printed either")
    assert capsys.readouterr().err == ""


def test_a_library_user_gets_no_stray_stderr_but_can_see_the_lines():
    # In a fresh interpreter, as a script using the library is: the package's
    # NullHandler keeps Python's last-resort handler from printing warnings;
    # the user's own configuration prints everything.
    script = """
import logging, sys
import fmu_moda
logging.getLogger("fmu_moda.bundle.ssp_master").warning("silent")
logging.getLogger("fmu_moda.pipeline.deduction").info("silent too")
if sys.argv[1] == "configured":
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    logging.getLogger("fmu_moda.pipeline.deduction").info("shown")
"""
    for mode, expected in (("plain", ""), ("configured", "fmu_moda.pipeline.deduction: shown\n")):
        done = subprocess.run([sys.executable, "-c", script, mode], capture_output=True, text=True)
        assert done.returncode == 0 and done.stderr == expected, done.stderr


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_failed_write_reaches_the_caller_instead_of_a_logging_traceback():
    # logging's own handlers swallow a failed write and print "--- Logging
    # error ---" with a traceback; the command line must see the OSError
    # and say it in one line.
    script = """
import logging, sys
from fmu_moda import logs
sys.stderr = open("/dev/full", "w")
try:
    with logs.print_to_stderr():
        logging.getLogger("fmu_moda.x").info("a line")
except OSError as error:
    print("raised", error.errno)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.stdout.split() == ["raised", "28"], done.stdout + done.stderr
