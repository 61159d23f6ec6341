import subprocess
import sys

# what only `orchard calibrate` needs (its procedure's optimiser, its scoring), and the solvers of
# the services: none is any other command's to wait for
NOT_AT_START = ("cli.calibration_run", "evaluation.calibration", "scipy.optimize", "toppra",
                "sklearn", "torch")


def test_the_command_line_starts_without_what_only_calibration_needs():
    probe = ("import sys, cli.main; cli.main.parser(); "
             f"print(' '.join(m for m in {NOT_AT_START!r} if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                            check=True).stdout.split()
    assert loaded == []


def test_checking_a_stored_map_loads_none_of_the_code_that_builds_one():
    # as if the stored map fitted (a fresh clone has none yet: the check would build it)
    probe = ("import sys, cli.lifecycle; from rich.console import Console; "
             "import services.harvest.reach.map_file as m; m.stored_map_fits = lambda p: True; "
             "cli.lifecycle.ensure_map(Console(quiet=True)); "
             "print(' '.join(m for m in ('pinocchio', 'services.harvest.reach.build') "
             "if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                            check=True).stdout.split()
    assert loaded == []
