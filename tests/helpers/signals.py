"""Child processes that obey Ctrl-C whatever started the test run.

A shell that runs a job in the background (``cmd &``, ``nohup``) starts it with SIGINT
ignored, and children inherit that: a Ctrl-C test would then see its child ignore SIGINT.
``preexec_fn=sigint_default`` gives the child the default disposition, so Python installs
its KeyboardInterrupt handler as it would for a user at a terminal.
"""

from __future__ import annotations

import signal


def sigint_default() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)
