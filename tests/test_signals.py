"""Stop signals that arrive together: prt stops once, quietly.

Two signals delivered before Python runs the first handler are both pending in C; the first
handler makes the OS ignore the rest (prt_cli.atomic.on_stop_signal), and CPython then finds
SIG_IGN for the second and reports "Signal N ignored due to race condition" with a traceback
unless prt drops that report. Blocking the signals, sending both and unblocking makes the
race certain instead of a matter of load.
"""

import subprocess
import sys
import textwrap

PROGRAM = textwrap.dedent("""
    import os, signal, sys
    from prt_cli.atomic import install_signal_handlers
    install_signal_handlers()
    both = {signal.SIGINT, signal.SIGTERM}
    signal.pthread_sigmask(signal.SIG_BLOCK, both)
    os.kill(os.getpid(), signal.SIGTERM)
    os.kill(os.getpid(), signal.SIGINT)
    try:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, both)
        for _ in range(1000):
            pass
    except BaseException as exc:
        print("stopped by", type(exc).__name__, file=sys.stderr)
        sys.exit(3)
    sys.exit(0)
""")


def test_two_pending_stop_signals_stop_once_without_a_traceback():
    proc = subprocess.run([sys.executable, "-c", PROGRAM], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 3, proc.stderr
    assert proc.stderr.strip().startswith("stopped by"), proc.stderr
    assert "Traceback" not in proc.stderr and "race condition" not in proc.stderr, proc.stderr
