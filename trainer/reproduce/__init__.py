"""``mhhtof reproduce`` (issue 12): the paper's results reproduced with our implementation, side by side with the
paper's numbers, whatever they are.

    budgets.py    the named budgets (smoke, small, full): steps, evaluation interval, variants, seeds, profiles
    paper.py      the paper's published numbers (Tables 6, 7, 8, 10) and which of our variants is which
    sweep.py      the runs of a budget, the state of a run folder, the training and evaluation tasks, the
                  held-out scenarios, the evaluation cache
    executors.py  where the tasks run: this process, a local process pool, or Ray (the optional ``ray`` extra)
    results.py    the run folders and cached evaluations read back
    tables.py     Tables 6, 7, 8 and 10 as CSV rows and Markdown
    findings.py   the generated sentences on where our numbers differ from the paper's, and why as far as known
    figures.py    Figs. 7-14 (trainer/curve_plot.py, trainer/plots.py)
    report.py     REPORT.md with its provenance
    pipeline.py   ``reproduce``: train, evaluate, report
"""
