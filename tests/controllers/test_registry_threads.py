"""The registry loads once, completely, when several threads first use it together.

A fresh Dask worker runs the lock-step tuning's seed threads (one per optimiser seed) before
anything else has asked the registry; they must all see every built-in. A forked local pool
worker inherits its parent's loaded registry, so only a fresh process shows the race.
"""

import subprocess
import sys
import textwrap

PROBE = textwrap.dedent(
    """
    import threading
    from wmrctl.registry import controller_names, get_controller
    start = threading.Barrier(8)
    seen = []
    def first_use():
        start.wait()  # all eight threads ask at once
        try:
            seen.append((get_controller("fuzzy").name, controller_names()))
        except Exception as exc:
            seen.append(("error", str(exc)))
    threads = [threading.Thread(target=first_use) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    names = controller_names()
    assert all(s == ("fuzzy", names) for s in seen), seen
    print(len(seen), len(names))
    """
)


def test_threads_that_first_use_the_registry_together_all_see_every_builtin():
    """Eight threads of a fresh process resolve "fuzzy" at the same moment: every one gets it
    and sees the whole, same list of controllers (before the fix, seven of eight got
    "unknown controller 'fuzzy' (registered: none)")."""
    for _ in range(3):  # a race: give it several fresh processes
        done = subprocess.run(
            [sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 0, done.stderr
        threads, names = map(int, done.stdout.split())
        assert threads == 8 and names >= 10
