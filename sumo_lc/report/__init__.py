"""Sweep reports from tables: DataFrames and text in, files out; no sweep, solver or SUMO.

* :mod:`sumo_lc.report.frames`: the runs table's columns and order, the ``Report`` tables;
* :mod:`sumo_lc.report.stats`: Wilson and bootstrap intervals (numbers in, intervals out);
* :mod:`sumo_lc.report.tables`: ``build_report(runs) -> Report`` (summary, paired);
* :mod:`sumo_lc.report.markdown`: ``summary.md``;
* :mod:`sumo_lc.report.plots`: the figures (matplotlib, Agg);
* :mod:`sumo_lc.report.output`: ``write_report(report, out_dir, ...)``.

Nothing is imported here, so that the light modules stay light (no matplotlib for tables).
"""
