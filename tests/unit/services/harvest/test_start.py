import subprocess
import sys

from services.harvest.node import PRELOAD


def test_the_harvest_starts_without_the_solvers_it_preloads():
    """Each preloaded module is one the service's own modules no longer import at start."""
    probe = ("import sys, services.harvest.node as n; "
             "print(' '.join(m for m in n.PRELOAD if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                            check=True).stdout.split()
    assert loaded == []
    assert {"toppra", "sklearn.cluster"} <= set(PRELOAD)
