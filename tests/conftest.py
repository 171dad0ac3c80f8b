"""What every test directory shares: the suite's processes take Ctrl-C as from a terminal.

A shell without job control starts a background command (``pytest &``, a CI step run that way)
with SIGINT ignored, and an ignored signal stays ignored in every child, so the tests that press
Ctrl-C on a run would see it ignored. With a handler installed here, the children start with the
default disposition (a handler does not survive ``exec``) and take SIGINT as users' runs do."""

from __future__ import annotations

import signal

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
