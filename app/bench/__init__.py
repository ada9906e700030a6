"""Benchmarks: how good ABBRA's decisions are (TSPTW instances) and how fast it runs.

* :mod:`app.bench.instances` reads the instance and best-known files;
* :mod:`app.bench.graph` is the metric-graph world (positions, turning around);
* :mod:`app.bench.sim` runs one instance as visit tasks in continuous time;
* :mod:`app.bench.policies`, :mod:`app.bench.abbra_policy`, :mod:`app.bench.ortools_policy`
  are the decision rules compared;
* :mod:`app.bench.tsptw` runs and summarises; :mod:`app.bench.report` makes Markdown
  tables of the JSON; :mod:`app.bench.suite` is ``bench all``; :mod:`app.bench.cli` the
  ``abbra bench`` verbs. Results and the commands behind them: ``app/bench/RESULTS.md``.
"""
