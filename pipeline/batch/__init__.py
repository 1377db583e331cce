"""`tallow batch`: many shots and wedges as tasks on a Dask cluster (local or remote).

plan.py    shots x wedges -> members (validated shots, run folders) and their tasks
tasks.py   what a worker runs: one stage over a frame range, with its log and done record
records.py when a task's outputs are already complete (re-running a batch skips them)
cluster.py a LocalCluster sized to the machine, or a client of a scheduler address
driver.py  submits tasks as their inputs become complete, collects results, cancels on Ctrl-C
report.py  the summary table and the contact sheet across a wedge
display.py one line per running task (frame, ETA) on a terminal, log lines elsewhere
cli.py     the argument parser and the command
"""
