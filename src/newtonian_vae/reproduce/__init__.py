"""``nvae reproduce``: every figure and table of the paper from one command, in one report.

Each step is one of the project's own commands (``nvae compare``, ``nvae collect``, ``nvae imitate``,
``nvae dmp``, the PR2 stand-in), run as a child process with ``--json``; a step that finished is
recorded in ``OUT/steps/NAME.json`` with a key (a hash of its command and the code version,
:func:`step_key`) and reused by the next call with the same key, and a step that stopped resumes
where its command resumes (training resumes from its checkpoint). A step made by other code is run
again, or with ``reuse_stale`` reused and marked stale. Then ``OUT/report.md`` and
``OUT/report.html`` (figures inline, viewable offline) hold one section per paper item: the paper's
claim, our figure beside it, the commands, the wall time and a verdict from the item's rule (the
pure functions :func:`contrast_verdict`, :func:`table1_verdict`, :func:`goals_verdict`,
:func:`standin_verdict`, :func:`dmp_verdict`), "incomplete" where anything the rule reads is missing::

    OUT/point_mass/ OUT/reacher/ OUT/fetch/   nvae compare reports (Figs. 2 and 4)
    OUT/reacher_demos/ OUT/table1/            demonstrations and nvae imitate (Table 1, Fig. 5)
    OUT/standin/                              the PR2 stand-in (Fig. 6)
    OUT/dmp_*/                                nvae dmp (Fig. 7)
    OUT/results/NAME.json  OUT/logs/NAME.log  each step's numbers and output
"""

from __future__ import annotations

from .render import markdown, to_html
from .runner import HEARTBEAT_S, run_reproduce, run_steps
from .sections import build_sections
from .steps import PAPER, Budget, Step, budget, step_key
from .verdicts import contrast_verdict, dmp_verdict, goals_verdict, standin_verdict, table1_verdict

__all__ = [
    "Budget",
    "HEARTBEAT_S",
    "PAPER",
    "Step",
    "budget",
    "build_sections",
    "contrast_verdict",
    "dmp_verdict",
    "goals_verdict",
    "markdown",
    "run_reproduce",
    "run_steps",
    "standin_verdict",
    "step_key",
    "table1_verdict",
    "to_html",
]
