"""What a run leaves behind, computed from its record.

``record`` fills the per-sample arrays and writes the CF/ACDD NetCDF log (with ``geo`` and
``log_metadata``); ``measures`` holds the figures of merit on arrays, ``metrics`` assembles
``metrics.json``, ``run_files`` writes a run's folder; ``trajectory_plot`` (the paper's Fig. 6)
and ``time_plots`` draw it; ``glider_dac`` exports the IOOS Glider DAC profiles. Every field:
``uuvsim/output/README.md``.
"""
