"""The Python side of filmcolor: what ``scripts/report``, ``scripts/model_comparison``,
``scripts/error_vs_runtime`` and their checkers share.

The executables are thin: each puts its own folder on ``sys.path``, parses its
command line and calls into this package.

Shared by every script
    ``io``        the files (invert's result.h5 and summary.json, lutgen's
                  truth.h5 and tables, CSV), atomic writes, ``fail`` (the
                  one-line error exit)
    ``cli``       argparse with one-line errors, argument validators, the
                  plotting-dependency check
    ``runners``   running lutgen, invert and scripts/report as subprocesses
    ``plots``     matplotlib (Agg backend) and figure helpers
    ``hypotheses`` the V-groove (L > 0) and grain (L = 0) hypotheses' names,
                  the model-comparison CSV's columns, a run's facet length

``scripts/report``
    ``report_inputs`` (the run, image, height map, --compare run),
    ``report_sections`` (one function per section, the HTML),
    ``report_numbers``, ``report_figures``, ``report_global_fit``,
    ``report_comparison``

``scripts/model_comparison``
    ``model_study``

``scripts/error_vs_runtime``
    ``runtime_design`` (columns, families, plans, targets; the checker's
    reference), ``runtime_sweep``, ``runtime_answers``, ``runtime_plot``

``cli``, ``io``, ``hypotheses`` and ``runtime_design`` use the standard
library only (h5py is imported where an HDF5 file is read), so the CSV
checkers run without numpy.
"""
