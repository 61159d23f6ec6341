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
