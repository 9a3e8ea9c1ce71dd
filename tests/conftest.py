"""The suite compiles the point functions of many robots and problems: at -O0 only
(``pmplan.planning.compiled.keyed_compiled`` would otherwise also start an -O1 build in
the background for each, competing for the cores). tests/test_plan_cache.py checks the
background build on its own."""

import os

os.environ.setdefault("PMPLAN_CFLAGS", "-O0")
