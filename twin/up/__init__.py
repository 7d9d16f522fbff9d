"""``twin up``: the whole rig-side chain on one machine, from a log to a recording and a report.

1. The log (``twin.up.demo``): the one given, or a generated field log (scenario
   ``field``, seed 000 well) whose truth model adds a formation change
   (``formation_change`` effect, harder rock from ``FORMATION_AT`` of the run, seed
   004_54ebcbd05eef0e09 Sect. 4); cached in the output directory under a name that holds
   its settings.
2. Services, each a separate ``python -m twin`` process (``twin.up.supervise``):
   ``twin router`` on a free loopback port, awaited by connecting to it; ``twin record``,
   ``twin run`` (the twin) and ``twin alerts`` started together and awaited on their
   liveliness tokens (``drill/R/alive/<service>``); then ``twin replay``.
3. A live view of the rig (``twin.status.Observer``, ``twin.up.view``) refreshed every
   ``REFRESH_S`` on a terminal, a compact line every ``LINE_EVERY_S`` otherwise.
4. When the replay ends (its process exits) or on SIGINT/SIGTERM: the twin and the alert
   node finish their queues, then the services stop in order (replay, twin, alerts,
   recorder, router; SIGTERM, bounded waits, SIGKILL after), the recording is checked with
   ``replay.mcaplog.read_log`` and ``twin diagnose`` writes its report on it
   (``twin.up.diagnosis``).

Children run in their own process group (a terminal's Ctrl-C reaches ``twin up`` only,
which stops them in order) and get SIGTERM if ``twin up`` itself dies (Linux
``PR_SET_PDEATHSIG``). Every child's output goes to ``<run>/logs/<service>.log``.
"""

from __future__ import annotations

from twin.up.demo import demo_log
from twin.up.run import UpResult, run_up
from twin.up.settings import UpError, UpSettings

__all__ = ["UpError", "UpResult", "UpSettings", "demo_log", "run_up"]
